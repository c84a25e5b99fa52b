"""Cache keys come from what determines a run: a change in a template, in a model constant or
in the LAMMPS version misses the cache."""
import shutil

import pytest

import beadchain as bc
from beadchain import _resources
from beadchain.engine import approach
from beadchain.search.runcache import RunCache


@pytest.fixture
def templates_copy(tmp_path, monkeypatch):
    """The package's templates and engine sources copied, so that a test may edit them."""
    from beadchain.engine.inputs import template_dir

    tdir = tmp_path / "templates"
    shutil.copytree(template_dir(), tdir)
    monkeypatch.setattr(_resources, "package_dir", lambda *a: tdir)
    _resources.code_fingerprint.cache_clear()
    yield tdir
    _resources.code_fingerprint.cache_clear()


def test_a_template_change_misses_the_run_cache(tmp_path, templates_copy):
    scene = bc.Scene(0.026, 0.072, 2, 0.10)
    cache = RunCache(tmp_path / "runs.jsonl")
    cache.put(scene, dict(outcome="thick"))
    assert RunCache(tmp_path / "runs.jsonl").get(scene) == dict(outcome="thick")
    before = approach.key(scene)
    with open(templates_copy / "scene.in.j2", "a") as fh:
        fh.write("\n# a changed template\n")
    _resources.code_fingerprint.cache_clear()
    assert RunCache(tmp_path / "runs.jsonl").get(scene) is None
    assert approach.key(scene) != before


def test_a_model_constant_or_lammps_version_change_misses_the_cache(tmp_path, monkeypatch):
    scene = bc.Scene(0.026, 0.072, 2, 0.10)
    RunCache(tmp_path / "runs.jsonl").put(scene, dict(outcome="thick"))
    _resources.code_fingerprint.cache_clear()
    engine = tmp_path / "engine"
    code = _resources.Path(_resources.__file__).resolve().parent
    shutil.copytree(code, engine / "beadchain")
    model = engine / "beadchain" / "model" / "energy.py"
    model.write_text(model.read_text().replace("return self.tau**3 / (12.0 * self.l)", "return self.tau**3 / (12.1 * self.l)"))
    monkeypatch.setattr(_resources, "__file__", str(engine / "beadchain" / "_resources.py"))
    try:
        assert RunCache(tmp_path / "runs.jsonl").get(scene) is None
        monkeypatch.setattr(_resources, "__file__", str(code / "_resources.py"))
        _resources.code_fingerprint.cache_clear()
        assert RunCache(tmp_path / "runs.jsonl").get(scene) == dict(outcome="thick")
        import beadchain.engine.lammps as lm

        monkeypatch.setattr(lm, "lammps_version", lambda: "1999.1.1")
        _resources.code_fingerprint.cache_clear()
        assert RunCache(tmp_path / "runs.jsonl").get(scene) is None
    finally:
        _resources.code_fingerprint.cache_clear()


def test_no_cache_writes_no_approach_file(tmp_path, monkeypatch):
    monkeypatch.setenv("BEADCHAIN_CACHE", str(tmp_path))
    approach._memo.clear()
    with approach.disk_cache(False):
        approach.get_approach(bc.Scene(0.026, 0.072, 2, 0.10))
    assert not list(tmp_path.glob("approach-*"))
    approach._memo.clear()


def test_the_imperfection_shares_keys_only_where_the_input_does_not_depend_on_it(tmp_path):
    # N = 2: the imperfection's force c (2 y0) is zero on the one free node (y0 = 0), so the
    # inputs of any two imperfections are the same and so are their keys; N = 4: they differ
    from beadchain.engine.inputs import write_inputs

    for N, same in ((2, True), (4, False)):
        a = bc.Scene(0.026, 0.072, N, 0.12)
        b = a.with_protocol(imperfection=1e-5)
        texts = []
        for name, s in (("a", a), ("b", b)):
            paths = write_inputs(s, tmp_path / f"{N}{name}", standalone=True)
            texts.append(paths["input"].read_text().replace(str(tmp_path / f"{N}{name}"), ""))
        assert (texts[0] == texts[1]) is same
        assert (RunCache.key(a) == RunCache.key(b)) is same
        assert (approach.key(a) == approach.key(b)) is same


def test_slow_from_shares_keys_where_one_rate_runs_throughout_and_never_splits_the_approach():
    # with no slower rate after contact nothing switches at slow_from: the same run
    a = bc.Scene(0.026, 0.072, 4, 0.12)
    assert RunCache.key(a) == RunCache.key(a.with_protocol(slow_from=0.01))
    # with one, the run differs, but the approach before contact is the same path
    b = a.with_protocol(rate_factor=0.02, approach_rate_factor=0.08)
    c = b.with_protocol(slow_from=0.01)
    assert RunCache.key(b) != RunCache.key(c)
    assert approach.key(b) == approach.key(c)


def test_the_wall_time_budget_is_not_in_the_keys(tmp_path):
    # a budget: a run ends within it with the result any budget gives, or raises and is not kept,
    # so a search rerun with a larger --wall-limit after one ran out finds the runs it finished
    for protocol in ("quasistatic", "dynamic"):
        a = bc.Scene(0.026, 0.072, 4, 0.12, protocol=bc.Protocol(protocol=protocol))
        b = a.with_protocol(wall_limit=7200.0)
        assert RunCache.key(a) == RunCache.key(b) and approach.key(a) == approach.key(b)
        assert RunCache.key(a) != RunCache.key(a.with_protocol(force_tol=1e-8, check_strain=1e-5))
        store = RunCache(tmp_path / f"{protocol}.jsonl")
        store.put(b, dict(outcome="thick", eps_contact=0.01, eps_snap=0.02, wall_s=1.0, steps=1))
        assert store.get(a)["outcome"] == "thick"


def test_a_checkout_in_front_of_the_installed_package_reads_its_own_templates_and_data(tmp_path):
    # a copy of the source tree on PYTHONPATH shadows the installed package: its code must not
    # render the installed templates (nor read the installed data), or code and templates mismatch
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(bc.__file__).resolve().parent.parent
    for name in ("beadchain", "lammps_templates"):
        shutil.copytree(repo / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__", "results"))
    code = ("from beadchain.engine.inputs import _environment; from beadchain._resources import DATA_DIR; "
            "print(_environment().loader.searchpath[0]); print(DATA_DIR)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120,
                         env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})
    assert out.returncode == 0, out.stderr[-2000:]
    templates, data = out.stdout.split()
    assert Path(templates) == tmp_path / "lammps_templates" and Path(data) == tmp_path / "beadchain" / "data"
