"""Bad input: each failure names the parameter, its value and the valid range, from API and CLI."""
import math

import pytest
from click.testing import CliRunner

import beadchain as bc
from beadchain.cli import main

BAD = [
    (dict(t=0.0), "t", "> 0"),
    (dict(t=-0.01), "t", "> 0"),
    (dict(t=0.08), "t", "smaller than T"),
    (dict(t=math.nan), "t", "finite"),
    (dict(T=math.inf), "T", "finite"),
    (dict(N=1), "N", ">= 2"),
    (dict(N=2.5), "N", "integer"),
    (dict(D=0.04), "D", "(t + T)/2"),
    (dict(D=0.0489), "D", "(t + T)/2"),
    (dict(Ec=0.0), "Ec", "> 0"),
    (dict(Ec=-1.0), "Ec", "> 0"),
]
GOOD = dict(t=0.026, T=0.072, N=2, D=0.10)


@pytest.mark.parametrize("change,name,text", BAD)
def test_api_rejects(change, name, text):
    with pytest.raises(bc.ParameterError) as err:
        bc.Scene(**{**GOOD, **change})
    assert err.value.name == name
    assert name in str(err.value) and text in str(err.value)


def _flags(d):
    return [f"--{k}={v}" for k, v in d.items()]


@pytest.mark.parametrize("change,name,text", [b for b in BAD if b[0] != {"N": 2.5}])
def test_cli_rejects_without_traceback(change, name, text):
    res = CliRunner().invoke(main, ["run"] + _flags({**GOOD, **change}))
    assert res.exit_code == 2
    assert f"invalid {name}" in res.output and text in res.output
    assert "Traceback" not in res.output


@pytest.mark.parametrize("flags,name", [(["--spread", "0.7"], "spread"), (["--tol", "0"], "tol"),
                                        (["--workers", "0"], "workers")])
def test_cli_dstar_rejects_search_settings(flags, name):
    res = CliRunner().invoke(main, ["dstar", "--t", "0.026", "--T", "0.072", "--N", "2", "--no-cache", *flags])
    assert res.exit_code == 2 and f"invalid {name}" in res.output and "Traceback" not in res.output


def test_cli_rejects_non_integer_N():
    res = CliRunner().invoke(main, ["run"] + _flags({**GOOD, "N": 2.5}))
    assert res.exit_code == 2 and "N" in res.output


@pytest.mark.parametrize("field,value", [("dt_factor", 0.0), ("dt_factor", 1.5), ("push", -1.0), ("rate", 0.0),
                                         ("eps_max", 0.95), ("protocol", "euler"), ("wall_limit", 0.0),
                                         ("slow_from", 0.0), ("slow_from", 0.95), ("slow_from", float("nan")),
                                         ("coast_rate_factor", 0.0), ("coast_rate_factor", 20.0),
                                         ("coast_rate_factor", float("inf")), ("coast_rate_factor", "fast")])
def test_protocol_rejects(field, value):
    with pytest.raises(bc.ParameterError) as err:
        bc.Protocol(**{field: value})
    assert err.value.name == field


def test_slow_from_is_refused_for_the_quasistatic_protocol():
    with pytest.raises(bc.ParameterError) as err:
        bc.Protocol(protocol="quasistatic", slow_from=0.01)
    assert err.value.name == "slow_from" and "dynamic" in str(err.value)


def test_scene_is_plain_data():
    s = bc.Scene(**GOOD)
    assert s == bc.Scene.from_dict(s.to_dict())
    assert hash(s) == hash(bc.Scene.from_dict(s.to_dict()))
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        s.t = 0.01
