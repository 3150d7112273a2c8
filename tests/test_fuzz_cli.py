"""Fuzzed command lines (hypothesis): one bad argument among good ones is always the one-line error.

Each example is a valid invocation of ``run``, ``sweep``, ``compare`` or
``schedule`` (output paths in a fresh directory, ``--workers 0``) with one
argument made invalid: a non-number, a wrong kind of number, a value out of
range (zero or negative where it must be positive, a lag or delay beyond the
run, a speed the trajectory cannot reach, a period longer than the ramp or so
short the run would exceed 20,000 samples), an unknown name, a malformed sweep
range.  ``archsim.cli.main`` runs in-process: exit 2, exactly one stderr line
naming the argument, no traceback, nothing on stdout, nothing written.
"""

from __future__ import annotations

import itertools
import tempfile
from collections import Counter
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from archsim.cli import main
from archsim.loop import registry

COUNTS: Counter = Counter()
_DIR = Path(tempfile.mkdtemp(prefix="archsim-fuzz-cli-"))
_SERIAL = itertools.count()

WORD = st.from_regex(r"[a-z][a-z0-9_]{0,9}", fullmatch=True)
NOT_A_NUMBER = st.sampled_from(["abc", "", "1,5", "one", "0x10", "1e", "nan", "inf", "-inf", "1e400", "--", "1..2"])
NOT_AN_INT = st.one_of(NOT_A_NUMBER, st.sampled_from(["1.5", "2.0", "1e3", "0.1"]))


def neg(lo: float = 1e-6, hi: float = 1e6):
    return st.floats(lo, hi).map(lambda x: f"-{x:.6f}")  # "-0.000001" parses as a negative number


def number_bad(low_open: bool):
    """Not a number, negative, or (for a quantity that must be > 0) zero."""
    zero = st.sampled_from(["0", "0.0", "-0", "0e0"]) if low_open else st.nothing()
    return st.one_of(NOT_A_NUMBER, neg(), zero)


def int_bad(low: int):
    return st.one_of(NOT_AN_INT, st.integers(-10**6, low - 1).map(str))


#: The plug-in names, from the registry (a new plug-in's name is valid, so never drawn as a bad one).
CONTROLLERS = tuple(p.name for p in registry.controllers())
IDENTIFIERS = tuple(p.name for p in registry.identifiers())


def name_bad(valid: tuple):
    return WORD.filter(lambda w: w not in valid).map(lambda w: "no_" + w)


# Per command: flag -> strategy of invalid values; the run's defaults are the PUMA 600 on the
# thesis trajectory at T = 16 ms: 183 samples, 2.928 s, fastest reachable speed 36.48 m/s.
RUN = {
    "--payload-kg": number_bad(False), "--friction": number_bad(False), "--noise-rad": number_bad(False),
    "--q-factor": number_bad(False),
    "--model-scale": number_bad(True), "--omega": number_bad(True), "--alpha": number_bad(True),
    "--r-factor": number_bad(True),
    "--seed": int_bad(0), "--id-every": int_bad(1),
    "--lag": st.one_of(int_bad(0), st.integers(183, 10**9).map(str)),
    "--speed": st.one_of(number_bad(True), st.floats(36.6, 1e6).map(repr), st.floats(1e-9, 0.011).map(repr)),
    "--period-s": st.one_of(number_bad(True), st.floats(0.1001, 1e3).map(repr), st.floats(1e-12, 1e-4).map(repr)),
    "--delay-s": st.one_of(NOT_A_NUMBER, neg()),
    "--controller": name_bad(CONTROLLERS),
    "--identifier": name_bad(IDENTIFIERS),
    "--id-mode": name_bad(("skip", "period")), "--id-input": name_bad(("applied", "computed")),
    "--engine": name_bad(("numba", "python")), "--plant": name_bad(("numba", "pinocchio")),
    "--robot": name_bad(()), "--trajectory": name_bad(()), "--arch": name_bad(()),
}
BAD_RANGE = st.sampled_from(["a", "3:1", "0:2:0", "1:2:3:4", ":", "1:", ",", "0:1e9", "1:2:-1", "", "nan"])
BAD_INT_RANGE = st.one_of(BAD_RANGE, st.sampled_from(["1.5", "0:2.5", "0.5:3:1"]))
SWEEP = {  # a comma list is a valid sweep value, so the bad values here are ranges and single values
    "--lag": st.one_of(BAD_INT_RANGE, st.integers(-10**6, -1).map(str), st.just("200")),
    "--id-every": st.one_of(BAD_INT_RANGE, st.integers(-10**6, 0).map(str)),
    "--speed": st.one_of(BAD_RANGE, st.sampled_from(["0", "1:2", "40", "1,100", "0.001"])),
    "--payload": st.one_of(BAD_RANGE, neg().map(str)), "--noise": st.one_of(BAD_RANGE, neg().map(str)),
    "--seed": st.one_of(BAD_INT_RANGE, st.integers(-10**6, -1).map(str)),
    "--controller": name_bad(CONTROLLERS),
    "--identifier": name_bad(IDENTIFIERS), "--id-mode": name_bad(("skip", "period")),
    "--processors": st.sampled_from(["2", "1:4"]),   # without --arch
    "--unit-us": st.sampled_from(["25", "10:30:10"]),  # without --arch
    "--omega": number_bad(True), "--samples": int_bad(1), "--format": name_bad(()),
    "--workers": int_bad(0), "--batch": int_bad(1), "--arch": name_bad(()),
}
COMPARE = {
    "--speeds": st.one_of(BAD_RANGE, st.sampled_from(["0", "40", "1.5,100", "0.0001"])),
    "--payload-kg": number_bad(False), "--noise-rad": number_bad(False), "--seed": int_bad(0),
    "--samples": st.one_of(int_bad(1), st.just("1000001")), "--controller": name_bad(CONTROLLERS),
    "--identifier": name_bad(IDENTIFIERS), "--format": name_bad(()), "CONFIG": name_bad(()),
}
SCHEDULE = {
    "--samples": st.one_of(int_bad(1), st.integers(100_001, 10**9).map(str)),
    "--unit-us": number_bad(True), "--gantt": WORD.map(lambda w: f"/no/such/dir/{w}.png"), "CONFIG": name_bad(()),
}
COMMANDS = {"run": RUN, "sweep": SWEEP, "compare": COMPARE, "schedule": SCHEDULE}


@st.composite
def invocations(draw):
    """(argv, the argument its error must name, output directory)."""
    command = draw(st.sampled_from(list(COMMANDS)))
    flag = draw(st.sampled_from(sorted(COMMANDS[command])))
    value = draw(COMMANDS[command][flag])
    out = _DIR / f"out{next(_SERIAL)}"
    out.mkdir()
    if command == "run":
        args = ["run", "--plot", str(out / "e.png"), flag, value]
    elif command == "sweep":
        args = ["sweep", "--out", str(out / "o"), "--store", str(out / "s"), "--quiet", "--no-plots", flag, value]
        if flag != "--workers":
            args += ["--workers", "0"]
        if flag == "--arch":
            args += ["--processors", "2"]
    elif command == "compare":
        configs = [value] if flag == "CONFIG" else ["uniprocessor"]
        args = ["compare", *configs, "--out", str(out / "o"), "--store", str(out / "s"), "--quiet", "--workers", "0"]
        if flag != "CONFIG":
            args += [flag, value]
    else:
        config = value if flag == "CONFIG" else "array_thesis"
        args = ["schedule", config, "--samples", "3"]
        if flag != "--gantt":
            args += ["--gantt", str(out / "g.png")]
        if flag != "CONFIG":
            args += [flag, value]
        if flag == "--samples":
            args = [a for i, a in enumerate(args) if not (a == "--samples" and args[i + 1] == "3") and
                    not (i > 0 and args[i - 1] == "--samples" and a == "3")]
    # An unreachable --speeds value of compare is reported by the run it would be (--speed).
    named = "--speed" if flag == "--speeds" else flag
    return args, named, out


def test_random_invalid_command_lines_give_one_line_naming_the_argument(capsys):
    per_command: Counter = Counter()

    @settings(max_examples=400, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(case=invocations())
    def prop(case):
        args, named, out = case
        capsys.readouterr()
        try:
            code = main(args)
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
        got = capsys.readouterr()
        lines = got.err.splitlines()
        assert code == 2, (args, got.err, got.out[:500])
        assert len(lines) == 1, (args, got.err)
        assert lines[0].startswith("archsim: error: ") and "Traceback" not in got.err
        assert named in lines[0], (args, lines[0])
        assert got.out == "", (args, got.out[:500])
        assert not any(out.iterdir()), (args, list(out.rglob("*")))
        COUNTS["invalid command lines"] += 1
        per_command[args[0]] += 1

    prop()
    print(f"\ninvalid command lines: {COUNTS['invalid command lines']} {dict(per_command)}")
    assert COUNTS["invalid command lines"] >= 400 and set(per_command) == set(COMMANDS)
