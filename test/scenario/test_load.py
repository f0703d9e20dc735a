"""scenario.load: a YAML file that does not parse gives ONE line naming the file, the line and
the column (PyYAML's own text spans up to 8 lines and names ``<unicode string>``)."""

from __future__ import annotations

import pytest

from eaob_teleop.cli.scenario import main
from eaob_teleop.errors import ConfigError
from eaob_teleop.scenario import load_scenario, load_yaml

#: (file text, line, column, words the message has)
BROKEN = [
    ("model: planar_2dof\ndt: 0.001\nplant: {theta: [1, 2}\n", 3, 21, ["expected ',' or ']'",
                                                                       "flow sequence at line 3"]),
    ("model: planar_2dof\ndt: 0.001\n  duration_s: 5\n", 3, 13, ["mapping values are not allowed"]),
    ("model: planar_2dof\n\tdt: 0.001\n", 2, 1, ["'\\t' that cannot start any token"]),
    ("description: \"no end\nmodel: planar_2dof\n", 3, 1, ["found unexpected end of stream",
                                                             "scalar at line 1, column 14"]),
]


@pytest.mark.parametrize("text,line,column,words", BROKEN, ids=["flow", "indent", "tab", "quote"])
def test_a_yaml_syntax_error_is_one_line_with_file_line_and_column(tmp_path, capsys, text, line,
                                                                    column, words):
    path = tmp_path / "broken.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg and "<unicode string>" not in msg
    assert msg.startswith(f"{path}, line {line}, column {column}: YAML syntax error: "), msg
    for w in words:
        assert w in msg, msg
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}, line {line}, column {column}" in err, err
    assert not (tmp_path / "out").exists()


def test_a_duplicate_key_names_the_file_and_both_lines(tmp_path, capsys):
    path = tmp_path / "dup.yaml"
    path.write_text("model: planar_2dof\ndt: 0.001\nplant:\n  theta: [1, 2]\n  theta: [1, 3]\n",
                    encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_yaml(path)
    assert str(info.value) == (f"theta: duplicate key in {path}, line 5, column 3 "
                               "(first given at line 4)")
    assert info.value.key == "theta"
    assert main(["run", str(path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_a_file_that_is_not_utf8_is_one_line(tmp_path, capsys):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("description: \"caf\xe9\"\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"not UTF-8 text \(byte 0xe9 at offset 17\)"):
        load_scenario(path)
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_yaml_text_is_named_string():
    with pytest.raises(ConfigError, match=r"^<string>, line 1, column 6: YAML syntax error"):
        load_yaml("a: [1")
