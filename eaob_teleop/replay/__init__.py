"""Recorded sessions: load a session bag into per-side series (:mod:`.session`), republish it
(:mod:`.playback`, the ``eaob-replay play`` schedule), re-run a side's estimator over it and sweep
its parameters (:mod:`.estimate`), and turn it into the offline runner's result, metrics and
plots (:mod:`.report`). The file format itself is :mod:`eaob_teleop.bag`.
"""
