"""Property-based fuzzing of the inputs a user types: every case ends with exit 0 and a valid
result, or exit 2 and one line naming what is wrong; never a traceback, never a hang."""
import math
import signal

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import beadchain as bc
from beadchain.cli import main
from beadchain.errors import BeadchainError

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=1e-6, max_value=1.0),
    st.integers(min_value=-10**6, max_value=10**6),
    st.sampled_from([0, -1, 1e-300, 1e300, 0.5, 0.05, 1e-13]),
)
text_numbers = st.one_of(
    numbers.map(repr),
    st.sampled_from(["", "abc", "1e", "--", "nan", "inf", "-inf", "0x10", "1,5", " 0.1", "$x", "1e-4\n", "'"]),
    st.text(max_size=8),
)


class Timeout(Exception):
    pass


@pytest.fixture
def deadline():
    def handler(*_):
        raise Timeout("a case ran longer than 30 s")

    old = signal.signal(signal.SIGALRM, handler)
    yield lambda s: signal.alarm(s)
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(t=numbers, T=numbers, N=st.one_of(st.integers(-5, 3000), numbers), D=numbers, Ec=numbers,
       push=numbers, rate_factor=numbers, imperfection=numbers, dt_factor=numbers, eps_max=st.one_of(st.none(), numbers))
def test_scene_and_protocol_validate_or_refuse(t, T, N, D, Ec, push, rate_factor, imperfection, dt_factor, eps_max):
    try:
        p = bc.Protocol(push=push, rate_factor=rate_factor, imperfection=imperfection, dt_factor=dt_factor, eps_max=eps_max)
        s = bc.Scene(t=t, T=T, N=N, D=D, Ec=Ec, protocol=p)
    except bc.ParameterError as exc:
        assert exc.name and str(exc).startswith("invalid ")
        return
    assert 0 < s.t < s.T < 0.5 and 2 <= s.N <= 2000 and s.D > 0.5 * (s.t + s.T)
    assert all(math.isfinite(v) for v in (s.t, s.T, s.D, s.Ec, p.push, p.rate_factor, p.imperfection))
    if s.N <= 300:
        from beadchain.engine.numerics import resolve

        try:
            num = resolve(s)  # a valid scene resolves to finite numerics, or names what is too slow
        except bc.ParameterError as exc:
            assert exc.name in ("rate", "rate_factor")
            return
        assert num.dt > 0 and num.max_steps >= 1 and math.isfinite(num.rate)


def _invoke(deadline, args):
    deadline(30)
    try:
        return CliRunner().invoke(main, args)
    finally:
        deadline(0)


def _with_flags(args, flags):
    return args + [x for flag, v in flags if v is not None for x in (flag, v)]


def _check(result):
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert result.exit_code in (0, 2), (result.exit_code, result.output)
    if result.exit_code == 2:  # one error line, last; notes (e.g. workers capped) may precede it
        lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
        assert lines and lines[-1].startswith("Error"), result.stderr
        assert all(ln.startswith("note:") for ln in lines[:-1]), result.stderr
        assert "Traceback" not in result.stderr


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(t=text_numbers, T=text_numbers, N=text_numbers, D=text_numbers,
       extra=st.lists(st.tuples(st.sampled_from(["--Ec", "--push", "--rate-factor", "--imperfection", "--dt-factor",
                                                 "--eps-max", "--max-steps", "--check-strain", "--wall-limit",
                                                 "--rate", "--gamma", "--damping-ratio", "--force-tol"]),
                                text_numbers), max_size=3))
def test_run_write_input_from_any_argument_strings(tmp_path_factory, deadline, t, T, N, D, extra):
    out = tmp_path_factory.mktemp("w")
    result = _invoke(deadline, _with_flags(["run", "--t", t, "--T", T, "--N", N, "--D", D, "--write-input", str(out)], extra))
    _check(result)
    if result.exit_code == 0:
        assert (out / "in.beadchain").exists() and (out / "beads.data").exists()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(N=text_numbers, t=st.one_of(st.none(), text_numbers), T=st.one_of(st.none(), text_numbers),
       xi=st.one_of(st.none(), text_numbers))
def test_theory_from_any_argument_strings(deadline, N, t, T, xi):
    _check(_invoke(deadline, _with_flags(["theory", "--N", N], (("--t", t), ("--T", T), ("--xi", xi)))))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tol=text_numbers, guess=st.one_of(st.none(), text_numbers), spread=st.one_of(st.none(), text_numbers),
       workers=st.one_of(st.none(), text_numbers))
def test_dstar_flags_are_checked_before_any_run(deadline, tmp_path_factory, tol, guess, spread, workers, monkeypatch):
    """Every dstar flag value is either refused at once or accepted; the search itself is
    replaced by a stand-in here, so that this test only sees the checking of its inputs."""
    import beadchain.search.dstar as dstar

    calls = []

    def fake_converge(search, run, protocol, guess, spread, check_strain, **kw):
        calls.append(1)
        raise BeadchainError("stand-in search: inputs accepted")

    monkeypatch.setattr(dstar, "converge", fake_converge)
    args = ["dstar", "--t", "0.026", "--T", "0.072", "--N", "2", "--tol", tol, "--no-cache"]
    result = _invoke(deadline, _with_flags(args, (("--guess", guess), ("--spread", spread), ("--workers", workers))))
    _check(result)
    assert result.exit_code == 2  # refused, or the stand-in's one-line error


# ---------------------------------------------------------------- writers and readers (beadchain.files)
KINDS = ("missing", "regular", "empty", "symlink", "dangling", "fifo", "device", "folder", "long", "unicode")


def _make(tmp, kind: str, content: bytes):
    import os

    base = tmp / ("é-ü" if kind == "unicode" else "x" * (240 if kind == "long" else 1))
    if kind in ("regular", "unicode", "long"):
        try:
            base.write_bytes(content)
        except OSError:  # a name too long for this file system: the writer must refuse it too
            pass
    elif kind == "empty":
        base.write_bytes(b"")
    elif kind == "symlink":
        (tmp / "target").write_bytes(content)
        base.symlink_to(tmp / "target")
    elif kind == "dangling":
        base.symlink_to(tmp / "nowhere")
    elif kind == "fifo":
        os.mkfifo(base)
    elif kind == "device":
        return "/dev/null"
    elif kind == "folder":
        base.mkdir()
    return base


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(KINDS), content=st.binary(max_size=64), new=st.binary(max_size=64))
def test_writers_write_regular_files_whole_or_refuse(tmp_path_factory, deadline, kind, content, new):
    import os

    from beadchain import files

    tmp = tmp_path_factory.mktemp("w")
    path = _make(tmp, kind, content)
    before = {p: (p.read_bytes() if p.is_file() and not p.is_symlink() else None) for p in tmp.iterdir()}
    deadline(30)
    try:
        target = files.output(path, "out")
    except bc.ParameterError as exc:
        assert exc.name == "out"
        after = {p: (p.read_bytes() if p.is_file() and not p.is_symlink() else None) for p in tmp.iterdir()}
        assert after == before  # refused: nothing touched
        return
    finally:
        deadline(0)
    assert not os.path.islink(target) and (not target.exists() or target.is_file())
    with files.atomic(target, "out", "wb") as fh:
        fh.write(new)
    assert target.read_bytes() == new
    assert [p.name for p in tmp.iterdir() if p.name.endswith(".part")] == []  # no temporary left


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(KINDS), content=st.one_of(st.binary(max_size=200), st.text(max_size=200).map(str.encode),
                                                      st.sampled_from([b"t,T\n0.02,0.03\n", b"\xef\xbb\xbft,T\n0.02,0.03\n",
                                                                       b'{"key": "k", "result": {"outcome": "thick"}}\n',
                                                                       b"SQLite format 3\x00", b"ITEM: TIMESTEP\n0\n"])))
def test_readers_read_or_refuse_any_file(tmp_path_factory, deadline, kind, content):
    from beadchain.analysis.trajectory import Trajectory
    from beadchain.search.runcache import RunCache
    from beadchain.study.sweep import check_database, read_pairs

    tmp = tmp_path_factory.mktemp("r")
    path = _make(tmp, kind, content)
    for read in (read_pairs, RunCache, check_database, Trajectory):
        deadline(30)  # a FIFO or a device must be refused, never read until the alarm
        try:
            read(path)
        except BeadchainError:
            pass
        finally:
            deadline(0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(KINDS), content=st.binary(max_size=64))
def test_a_database_path_is_a_regular_file_or_refused(tmp_path_factory, kind, content):
    import os

    from beadchain.study.sweep import check_database

    tmp = tmp_path_factory.mktemp("d")
    path = _make(tmp, kind, content)
    try:
        check_database(path)
    except BeadchainError:
        return
    assert not os.path.islink(path) and (not os.path.exists(path) or os.path.isfile(path))
