#!/usr/bin/env bash
# Build and install everything the project needs into ./.venv (idempotent, fast when up to date).
#
#   bash scripts/setup.sh            # from anywhere; works in a fresh clone
#
# Steps (each is skipped when its inputs are unchanged since its last success; the hashes live in
# .venv/.eaob_setup_stamp, so deleting .venv, or that file, redoes everything):
#   1 venv        create .venv with python3.11 (or $PYTHON) if missing
#   2 packages    pip at the locked version, then `pip install -r requirements.lock`
#   3 cmake-paths point the ROS wheels' hard-coded builder paths (/opt/python/cp311-cp311/...) at
#                 this interpreter's include dir and numpy's include dir
#   4 msg         cmake-build msg/ (eaob_teleop_msgs) into build/msg, install into the venv prefix
#   5 package     pip install -e . --no-deps (console_scripts into .venv/bin, share/eaob_teleop/...);
#                 its build_ext compiles the C kernels eaob_teleop/native/_*_kernel.c (optional);
#                 the venv as an ament prefix for `ros2 run eaob_teleop <node>`: the index marker,
#                 lib/eaob_teleop/<console script>, AMENT_PREFIX_PATH in .venv/bin/activate
#   6 verify      import rclpy and the generated messages in a fresh interpreter; the kernels' status
#
# Environment: PYTHON (interpreter for a new venv, default python3.11), CC (the kernels' compiler,
# default gcc), EAOB_NO_C_KERNEL=1 (build without the kernels), EAOB_SETUP_FORCE=1 (ignore the
# stamps, redo every step), EAOB_SETUP_VERBOSE=1 (show the commands' output even on success).
set -euo pipefail
set -o errtrace  # the ERR trap (the FAILED report) also fires inside functions

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

VENV="$ROOT/.venv"
VPY="$VENV/bin/python"
STAMP="$VENV/.eaob_setup_stamp"
BUILD_MSG="$ROOT/build/msg"
LOG_DIR="$ROOT/build/setup-logs"
PY_FOR_VENV="${PYTHON:-python3.11}"
BUILDER_PYINC="/opt/python/cp311-cp311/include/python3.11"
BUILDER_NPINC="/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"
TOTAL=6
T0=$(date +%s.%N)

# The ROS wheels' ros_wheels_bootstrapper.pth re-execs every venv interpreter once with
# LD_LIBRARY_PATH pointing at the venv's ROS libraries, unless this guard is already set. A value
# inherited from some other process (another venv, a pytest run) must not stop ours from doing so.
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
export PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_INPUT=1

mkdir -p "$LOG_DIR"
CURRENT_STEP=""
CURRENT_LOG=""

say() { echo "[setup] $*"; }

on_error() {
    local rc=$?
    echo "setup.sh: FAILED at step '${CURRENT_STEP:-?}' (exit $rc)" >&2
    if [[ -n "$CURRENT_LOG" && -s "$CURRENT_LOG" ]]; then
        echo "---- output of the failed command ($CURRENT_LOG) ----" >&2
        tail -n 200 "$CURRENT_LOG" >&2
        echo "---- end of output ----" >&2
    fi
    exit "$rc"
}
trap on_error ERR

# run CMD...: run a command with its output in the step's log (shown on failure, or always with
# EAOB_SETUP_VERBOSE=1); a failure ends the script through on_error.
run() {
    echo "+ $*" >> "$CURRENT_LOG"
    if [[ "${EAOB_SETUP_VERBOSE:-0}" == 1 ]]; then
        "$@" 2>&1 | tee -a "$CURRENT_LOG"
        return "${PIPESTATUS[0]}"
    fi
    "$@" >> "$CURRENT_LOG" 2>&1
}

step() {  # step N KEY "description"
    CURRENT_STEP="$1/$TOTAL $2: $3"
    CURRENT_LOG="$LOG_DIR/$1-$2.log"
    : > "$CURRENT_LOG"
    say "step $1/$TOTAL: $3"
}

# --- stamps: one "KEY HASH" line per step in $STAMP ------------------------------------------
stamp_get() { [[ -f "$STAMP" ]] && awk -v k="$1" '$1 == k { print $2 }' "$STAMP" || true; }
stamp_set() {
    local tmp="$STAMP.tmp"
    { [[ -f "$STAMP" ]] && awk -v k="$1" '$1 != k' "$STAMP"; echo "$1 $2"; } > "$tmp" || true
    mv "$tmp" "$STAMP"
}
up_to_date() {  # up_to_date KEY HASH: true when the stamp matches (and no force)
    [[ "${EAOB_SETUP_FORCE:-0}" != 1 && "$(stamp_get "$1")" == "$2" ]]
}
skip() { say "    up to date, skipped ($1)"; }
CHANGED=0  # set when any step did work: step 6 then verifies

# hash_of PATH...: one hash over the names and contents of the files (directories recursively,
# __pycache__ and build products excluded); missing paths hash as "absent".
hash_of() {
    local p
    for p in "$@"; do
        if [[ -d "$p" ]]; then
            find "$p" -type f ! -path '*/__pycache__/*' ! -name '*.pyc' ! -name '*.so' -print0 \
                | LC_ALL=C sort -z | xargs -0 -r sha256sum
        elif [[ -f "$p" ]]; then
            sha256sum "$p"
        else
            echo "absent $p"
        fi
    done | sha256sum | cut -c1-64
}

LOCK_HASH="$(hash_of requirements.lock)"

# --- 1. venv -------------------------------------------------------------------------------------
step 1 venv "Python virtual environment .venv"
# -S: no site, so no .pth (and no ROS re-exec) just to ask the version.
if [[ -x "$VPY" ]] && "$VPY" -S -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
    skip "$("$VPY" -S -c 'import sys; print(sys.version.split()[0])') at .venv"
else
    if ! command -v "$PY_FOR_VENV" > /dev/null; then
        echo "no $PY_FOR_VENV on PATH (set PYTHON=/path/to/python3.11)" > "$CURRENT_LOG"
        false
    fi
    [[ -e "$VENV" ]] && run rm -rf "$VENV"
    run "$PY_FOR_VENV" -m venv "$VENV"
    say "    created .venv with $("$VPY" -S -c 'import sys; print(sys.version.split()[0])')"
    CHANGED=1
fi

# --- 2. packages from the lock ----------------------------------------------------------------
step 2 packages "Python packages from requirements.lock"
if up_to_date packages "$LOCK_HASH"; then
    skip "requirements.lock unchanged"
else
    PIP_PIN="$(grep -iE '^pip==' requirements.lock || true)"
    run "$VPY" -m pip install --upgrade "${PIP_PIN:-pip}"
    run "$VPY" -m pip install -r requirements.lock
    stamp_set packages "$LOCK_HASH"
    # New files from the wheels: the CMake path fix and everything built on them are stale now.
    stamp_set cmake-paths none
    stamp_set msg none
    say "    installed $(grep -cvE '^\s*(#|$)' requirements.lock) pinned packages"
    CHANGED=1
fi

# --- 3. CMake path fix ---------------------------------------------------------------------------
step 3 cmake-paths "fix the ROS wheels' hard-coded CMake include paths"
PATHS_HASH="$(printf '%s\n' "$LOCK_HASH" "$VENV" | sha256sum | cut -c1-64)"
if up_to_date cmake-paths "$PATHS_HASH"; then
    skip "already pointing at this interpreter"
else
    # sysconfig's include dir is the base interpreter's (venvs have none of their own).
    PYINC="$("$VPY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])' 2>> "$CURRENT_LOG")"
    NPINC="$("$VPY" -c 'import numpy; print(numpy.get_include())' 2>> "$CURRENT_LOG")"
    echo "python include: $PYINC; numpy include: $NPINC" >> "$CURRENT_LOG"
    if [[ ! -f "$PYINC/Python.h" ]]; then
        echo "no Python.h in $PYINC: install the development headers of $PY_FOR_VENV" >> "$CURRENT_LOG"
        false
    fi
    [[ -f "$NPINC/numpy/arrayobject.h" ]] || { echo "no numpy headers in $NPINC" >> "$CURRENT_LOG"; false; }
    # Every text file of the venv that names either builder path: the *rosidl_generator_pyExport.cmake
    # targets of all message packages, and a few pkg-config files. (The ament index's
    # parent_prefix_path entries name /opt/python/cp311-cp311 alone; nothing here reads them.)
    mapfile -d '' FILES < <(grep -rlIZ -e "$BUILDER_PYINC" -e "$BUILDER_NPINC" \
        "$VENV/share" "$VENV/lib" 2>/dev/null || true)
    if (( ${#FILES[@]} )); then
        run sed -i -e "s#$BUILDER_PYINC#$PYINC#g" -e "s#$BUILDER_NPINC#$NPINC#g" "${FILES[@]}"
    fi
    LEFT="$(grep -rlI -e "$BUILDER_PYINC" -e "$BUILDER_NPINC" "$VENV/share" "$VENV/lib" 2>/dev/null || true)"
    if [[ -n "$LEFT" ]]; then echo "still naming the builder paths: $LEFT" >> "$CURRENT_LOG"; false; fi
    say "    rewrote ${#FILES[@]} files"
    stamp_set cmake-paths "$PATHS_HASH"
    CHANGED=1
fi

# --- 4. msg/ -> eaob_teleop_msgs -----------------------------------------------------------------
step 4 msg "build and install msg/ (eaob_teleop_msgs) with CMake"
MSG_HASH="$(printf '%s\n' "$LOCK_HASH" "$VENV" "$(hash_of msg)" | sha256sum | cut -c1-64)"
# (-S skips site, which is also what makes sys.prefix the venv's: build the path by hand.)
SITE="$VENV/lib/python$("$VPY" -S -c 'import sys; print("%d.%d" % sys.version_info[:2])')/site-packages"
if up_to_date msg "$MSG_HASH" && [[ -f "$SITE/eaob_teleop_msgs/msg/__init__.py" ]]; then
    skip "msg/ unchanged"
else
    command -v cmake > /dev/null || { echo "cmake not found on PATH" >> "$CURRENT_LOG"; false; }
    # A clean build each time: the CMake cache remembers the venv and the wheels' paths.
    run rm -rf "$BUILD_MSG"
    export VIRTUAL_ENV="$VENV"
    PATH="$VENV/bin:$PATH" CMAKE_PREFIX_PATH="$VENV" AMENT_PREFIX_PATH="$VENV" \
        run cmake -S msg -B "$BUILD_MSG" \
            -DCMAKE_INSTALL_PREFIX="$VENV" \
            -DPython3_EXECUTABLE="$VPY" \
            -DBUILD_TESTING=OFF \
            -DCMAKE_BUILD_TYPE=Release
    PATH="$VENV/bin:$PATH" CMAKE_PREFIX_PATH="$VENV" AMENT_PREFIX_PATH="$VENV" \
        run cmake --build "$BUILD_MSG" -j "$(nproc 2>/dev/null || echo 2)"
    PATH="$VENV/bin:$PATH" run cmake --install "$BUILD_MSG"
    stamp_set msg "$MSG_HASH"
    say "    installed eaob_teleop_msgs into .venv"
    CHANGED=1
fi

# --- 5. the eaob_teleop package itself, and its C kernels -----------------------------------------
step 5 package "pip install -e . (eaob_teleop, console_scripts, C kernels)"
# The package build compiles every eaob_teleop/native/_<name>_kernel.c into _<name>_kernel.so beside
# it (setup.py's build_ext): its inputs are the sources and the compiler, so they are in the hash.
# A library of an earlier layout whose source is gone (e.g. estimation/_ieaob_kernel.so): removed.
while IFS= read -r so; do
    [[ -f "${so%.so}.c" ]] || { rm -f "$so"; say "    removed $so (its source is gone)"; }
done < <(find eaob_teleop -name '_*_kernel.so' -type f 2>/dev/null)
mapfile -t KERNEL_SRCS < <(find eaob_teleop/native -name '_*_kernel.c' -type f 2>/dev/null | LC_ALL=C sort)
KCC="${CC:-gcc}"
CC_ID="$(command -v "${KCC%% *}" 2>/dev/null || echo none) $($KCC -dumpfullversion 2>/dev/null || true)"
PKG_HASH="$(printf '%s\n' "$LOCK_HASH" "$VENV" "$(hash_of setup.py setup.cfg package.xml resource scripts/setup.sh \
    "${KERNEL_SRCS[@]}")" "$CC_ID" "${EAOB_NO_C_KERNEL:-0}" | sha256sum | cut -c1-64)"
SHARE="$VENV/share/eaob_teleop"
AMENT_PTH="$SITE/eaob_ament_prefix.pth"
# `ros2 run eaob_teleop X` / `ros2 pkg executables eaob_teleop` (ros2pkg.api.get_executable_paths)
# run the executable files in <prefix>/lib/eaob_teleop/ of the ament prefix that holds the package.
LIBEXEC="$VENV/lib/eaob_teleop"
ACTIVATE="$VENV/bin/activate"
# console_scripts: the names of eaob_teleop's console scripts, from its installed metadata (what
# pip put into .venv/bin); nothing when it is not installed
console_scripts() {
    local ep
    for ep in "$SITE"/eaob_teleop-*.dist-info/entry_points.txt; do
        [[ -f "$ep" ]] || continue
        awk '/^\[/ { s = ($0 == "[console_scripts]"); next }
             s && /=/ { sub(/[ \t]*=.*/, ""); print }' "$ep"
    done
}
# libexec_as_installed: lib/eaob_teleop holds exactly one executable per console script
libexec_as_installed() {
    local names have
    names="$(console_scripts | LC_ALL=C sort)"
    [[ -n "$names" && -d "$LIBEXEC" ]] || return 1
    have="$(find "$LIBEXEC" -mindepth 1 -maxdepth 1 -type f -perm -u+x -printf '%f\n' | LC_ALL=C sort)"
    [[ "$have" == "$names" && -z "$(find "$LIBEXEC" -mindepth 1 ! -type f -print -quit)" ]]
}
# patch_activate: .venv/bin/activate puts the venv first on AMENT_PREFIX_PATH (an overlay of any ROS
# setup sourced before it, as a sourced colcon install/ would be), deactivate restores the old value:
# so a `ros2` that is not the venv's interpreter (a full ROS 2 install's) finds eaob_teleop too.
# The two blocks sit between ACTIVATE_BEGIN / ACTIVATE_END lines and are written anew each time.
ACTIVATE_BEGIN="# >>> eaob_teleop (scripts/setup.sh): the venv is an ament prefix >>>"
ACTIVATE_END="# <<< eaob_teleop <<<"
patch_activate() {
    local restore add
    restore="    $ACTIVATE_BEGIN
    if [ -n \"\${_EAOB_OLD_AMENT_PREFIX_PATH+set}\" ] ; then
        if [ -n \"\$_EAOB_OLD_AMENT_PREFIX_PATH\" ] ; then
            AMENT_PREFIX_PATH=\"\$_EAOB_OLD_AMENT_PREFIX_PATH\"
            export AMENT_PREFIX_PATH
        else
            unset AMENT_PREFIX_PATH
        fi
        unset _EAOB_OLD_AMENT_PREFIX_PATH
    fi
    $ACTIVATE_END"
    add="$ACTIVATE_BEGIN
# share/ament_index, share/eaob_teleop and lib/eaob_teleop are in the venv: first on
# AMENT_PREFIX_PATH, so \`ros2 run eaob_teleop <node>\` / \`ros2 pkg executables eaob_teleop\` find it
_EAOB_OLD_AMENT_PREFIX_PATH=\"\${AMENT_PREFIX_PATH:-}\"
case \":\${AMENT_PREFIX_PATH:-}:\" in
    *\":\$VIRTUAL_ENV:\"*) ;;
    *) AMENT_PREFIX_PATH=\"\$VIRTUAL_ENV\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}\" ;;
esac
export AMENT_PREFIX_PATH
$ACTIVATE_END"
    # (the restore goes into deactivate(), before its `unset VIRTUAL_ENV`)
    B="$ACTIVATE_BEGIN" E="$ACTIVATE_END" R="$restore" S="$add" awk '
        { t = $0; sub(/^[ \t]+/, "", t) }
        t == ENVIRON["B"] { skipping = 1; next }
        skipping { if (t == ENVIRON["E"]) skipping = 0; next }
        !done && $0 == "    unset VIRTUAL_ENV" { print ENVIRON["R"]; done = 1 }
        { print }
        END { print ENVIRON["S"]; if (!done) exit 3 }' "$ACTIVATE" > "$ACTIVATE.tmp" \
        || { echo "no '    unset VIRTUAL_ENV' in $ACTIVATE's deactivate(): it will not restore AMENT_PREFIX_PATH" \
             >> "$CURRENT_LOG"; }
    mv "$ACTIVATE.tmp" "$ACTIVATE"
}
# kernels_as_built: every library the last build made is still there (the stamp "kernels" lists
# the sources it could not compile, comma-separated, "-" for none)
kernels_as_built() {
    local src missing
    missing=",$(stamp_get kernels),"
    for src in "${KERNEL_SRCS[@]}"; do
        [[ -f "${src%.c}.so" || "$missing" == *",$src,"* ]] || return 1
    done
}
if up_to_date package "$PKG_HASH" && compgen -G "$SITE/eaob_teleop-*.dist-info" > /dev/null \
        && [[ -f "$AMENT_PTH" && -L "$SHARE/package.xml" ]] && kernels_as_built \
        && libexec_as_installed && grep -qxF "$ACTIVATE_BEGIN" "$ACTIVATE"; then
    skip "setup.py, setup.cfg, package.xml, resource/, the C kernels unchanged"
else
    # --no-deps: the lock installed the dependencies; --no-build-isolation: build with the locked
    # setuptools, no index access. -v: build_ext's lines (compiler command, warning) in the log.
    run "$VPY" -m pip install -v --no-deps --no-build-isolation -e .
    NOT_BUILT=()
    for src in "${KERNEL_SRCS[@]}"; do [[ -f "${src%.c}.so" ]] || NOT_BUILT+=("$src"); done
    if (( ${#NOT_BUILT[@]} )); then
        # build_ext's one warning line (no compiler, EAOB_NO_C_KERNEL=1), shown here as well
        W="$(grep -m1 -o 'WARNING: C kernels not compiled.*' "$CURRENT_LOG" || true)"
        echo "[setup] ${W:-WARNING: ${NOT_BUILT[*]} not compiled, the numpy path will be used}" >&2
    fi
    stamp_set kernels "$(IFS=,; echo "${NOT_BUILT[*]:--}")"
    # An editable wheel carries no data_files: lay out the ROS side of the install by hand, as
    # `colcon build --symlink-install` would: the ament index marker, and share/eaob_teleop/ with
    # package.xml and config/ as links into the tree (config edits are live, no reinstall).
    run mkdir -p "$VENV/share/ament_index/resource_index/packages" "$SHARE"
    run cp -f "resource/eaob_teleop" "$VENV/share/ament_index/resource_index/packages/eaob_teleop"
    run ln -sfn "$ROOT/package.xml" "$SHARE/package.xml"
    run ln -sfn "$ROOT/config" "$SHARE/config"
    # lib/eaob_teleop/: one executable per console script, where `ros2 run` looks (colcon and
    # `setup.py install` put them there through setup.cfg; pip only into bin/): a copy of pip's
    # shim (the venv's interpreter, the entry point). Made anew: a script dropped from setup.py goes.
    mapfile -t SCRIPTS < <(console_scripts)
    (( ${#SCRIPTS[@]} )) || { echo "no console_scripts in eaob_teleop's installed metadata" >> "$CURRENT_LOG"; false; }
    run rm -rf "$LIBEXEC.tmp"
    run mkdir -p "$LIBEXEC.tmp"
    for name in "${SCRIPTS[@]}"; do
        [[ -x "$VENV/bin/$name" ]] || { echo "pip installed no .venv/bin/$name" >> "$CURRENT_LOG"; false; }
        run install -m 755 "$VENV/bin/$name" "$LIBEXEC.tmp/$name"
    done
    run rm -rf "$LIBEXEC"
    run mv "$LIBEXEC.tmp" "$LIBEXEC"
    # The venv is the ROS install prefix, but nothing "sources" it: this .pth adds it to
    # AMENT_PREFIX_PATH in every venv interpreter (and so in its children), so that
    # ament_index_python finds eaob_teleop, eaob_teleop_msgs and the wheels' packages. Last, so that
    # an overlay the user sourced (e.g. a colcon install/) still takes precedence, as with ROS.
    # A shell that sourced .venv/bin/activate has the venv on AMENT_PREFIX_PATH (patch_activate).
    echo 'import os, sys; _p = [x for x in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if x]; os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(_p + ([] if sys.prefix in _p else [sys.prefix])); del _p' \
        > "$AMENT_PTH"
    patch_activate
    stamp_set package "$PKG_HASH"
    say "    installed eaob_teleop (editable)"
    CHANGED=1
fi

# --- 6. verify -------------------------------------------------------------------------------------
step 6 verify "import check in a fresh interpreter"
if [[ "$CHANGED" == 0 && "${EAOB_SETUP_FORCE:-0}" != 1 ]]; then
    skip "nothing changed"
else
    [[ -x "$VENV/bin/eaob-scenario" ]] || { echo "console script .venv/bin/eaob-scenario missing" >> "$CURRENT_LOG"; false; }
    # From / so that eaob_teleop comes from the editable install, not from the working directory.
    run env -C / "$VPY" -c '
import rclpy, numpy, yaml, matplotlib, pinocchio
from std_msgs.msg import Header
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray
from std_srvs.srv import Trigger
from eaob_teleop_msgs.msg import Estimate, TeleopPacket, RelayStats
import eaob_teleop
from ament_index_python.packages import get_package_share_directory
import os
assert os.path.isfile(os.path.join(get_package_share_directory("eaob_teleop"), "package.xml"))
assert os.path.isdir(os.path.join(get_package_share_directory("eaob_teleop_msgs"), "msg"))
e = Estimate(position=[1.0, 2.0], estimator="ieaob1")
assert list(e.position) == [1.0, 2.0], e.position
print("ok: rclpy", rclpy.__file__, "| eaob_teleop", eaob_teleop.__file__)
from eaob_teleop import native
for name, why in native.status().items():
    print("kernel", name + ":", why)
'
    say "    rclpy, eaob_teleop_msgs and eaob_teleop import"
    while IFS= read -r line; do say "    $line"; done < <(grep '^kernel ' "$CURRENT_LOG" || true)
fi

CURRENT_STEP=""
say "done in $(awk -v a="$T0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }') s; activate with: source .venv/bin/activate"
