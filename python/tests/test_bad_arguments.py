"""Every public function answers a bad argument itself, by name, before anything runs:
``TypeError`` for the wrong type (no string is taken for a number), ``ValueError`` for a bad
value; for a dict scenario the message names the field path. Never a message about the
internal request (JSON positions, "Out of range float values", numpy's own words)."""

import math
import warnings

import numpy as np
import pytest

import spinx

INTERNAL = ("line 1 column", "JSON", "expected usize", "expected f64", "options:", "could not convert")


def scenario():
    return {
        "airframe": {"preset": "m2s2"},
        "controls": {"rudder": 30.0, "aileron_left": 0.0, "aileron_right": 0.0, "elevator": 0.0},
        "aero": {"method": "hykal"},
        "initial": {"type": "launch", "alpha_deg": 50.0, "v_fps": 60.0, "spin_rate_deg_s": -250.0},
        "run": {"duration_s": 2.0, "window_s": 1.0},
    }


def refused(kind, names, call):
    """`call()` raises `kind`, whose message names every one of `names` and nothing internal."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(kind) as e:
            call()
    msg = str(e.value)
    for n in names:
        assert n in msg, f"`{msg}` should name `{n}`"
    for bad in INTERNAL:
        assert bad not in msg, f"`{msg}` describes the internal request ({bad})"
    return msg


WRONG_TYPES = ["30", None, [1.0], {"a": 1}, True]
BAD_NUMBERS = [math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("name", ["alpha", "beta", "v", "p", "q", "r"])
@pytest.mark.parametrize("bad", WRONG_TYPES[:2] + [True])
def test_coeffs_state_of_a_wrong_type_is_a_type_error(name, bad):
    args = dict(alpha=30.0, beta=0.0, v=100.0)
    args[name] = bad
    refused(TypeError, ["coeffs", name], lambda: spinx.coeffs(**args))


@pytest.mark.parametrize("name", ["alpha", "beta", "v", "p", "q", "r"])
@pytest.mark.parametrize("bad", BAD_NUMBERS)
def test_coeffs_state_not_finite_is_a_value_error(name, bad):
    args = dict(alpha=30.0, beta=0.0, v=100.0)
    args[name] = bad
    refused(ValueError, ["coeffs", name], lambda: spinx.coeffs(**args))
    args[name] = np.array([1.0, bad])
    if name == "v":
        args[name] = np.array([100.0, bad])
    refused(ValueError, ["coeffs", name], lambda: spinx.coeffs(**args))


def test_coeffs_negative_speed_and_huge_controls_are_value_errors():
    refused(ValueError, ["coeffs", "v"], lambda: spinx.coeffs(30.0, 0.0, -5.0))
    refused(ValueError, ["coeffs", "v"], lambda: spinx.coeffs(30.0, 0.0, np.array([100.0, 0.0])))
    for name in ["rudder", "aileron_left", "aileron_right", "elevator"]:
        refused(ValueError, ["coeffs", name], lambda: spinx.coeffs(30.0, 0.0, 100.0, **{name: 1e9}))
        refused(ValueError, ["coeffs", name], lambda: spinx.coeffs(30.0, 0.0, 100.0, **{name: math.nan}))
        refused(TypeError, ["coeffs", name], lambda: spinx.coeffs(30.0, 0.0, 100.0, **{name: "5"}))


def test_coeffs_arrays_empty_mismatched_or_of_text_are_refused_by_name():
    refused(ValueError, ["coeffs", "alpha"], lambda: spinx.coeffs(np.array([]), 0.0, 100.0))
    refused(ValueError, ["coeffs", "alpha", "beta"], lambda: spinx.coeffs([1.0, 2.0, 3.0], [1.0, 2.0], 100.0))
    refused(TypeError, ["coeffs", "alpha"], lambda: spinx.coeffs(np.array(["1", "2"]), 0.0, 100.0))
    refused(TypeError, ["coeffs", "beta"], lambda: spinx.coeffs([1.0, 2.0], np.array([True, False]), 100.0))


def test_coeffs_options_of_a_wrong_type_or_value():
    refused(TypeError, ["coeffs", "method"], lambda: spinx.coeffs(30.0, 0.0, 100.0, method=3))
    refused(ValueError, ["coeffs", "method"], lambda: spinx.coeffs(30.0, 0.0, 100.0, method="zz"))
    refused(TypeError, ["coeffs", "model"], lambda: spinx.coeffs(30.0, 0.0, 100.0, model=2))
    refused(ValueError, ["coeffs", "model"], lambda: spinx.coeffs(30.0, 0.0, 100.0, model="m9"))
    refused(ValueError, ["coeffs", "cg"], lambda: spinx.coeffs(30.0, 0.0, 100.0, cg=[1.0]))
    refused(TypeError, ["coeffs", "cg"], lambda: spinx.coeffs(30.0, 0.0, 100.0, cg="abc"))
    refused(ValueError, ["coeffs", "cg[1]"], lambda: spinx.coeffs(30.0, 0.0, 100.0, cg=[25.0, math.nan, 0.0]))
    refused(TypeError, ["coeffs", "cg[0]"], lambda: spinx.coeffs(30.0, 0.0, 100.0, cg=["25", 0.0, 0.0]))
    for flag in ["new_lookup", "symmetric_rotary", "clamp", "osc_through_zero", "strict"]:
        refused(TypeError, ["coeffs", flag], lambda: spinx.coeffs(30.0, 0.0, 100.0, **{flag: "yes"}))
    refused(TypeError, ["coeffs", "db"], lambda: spinx.coeffs(30.0, 0.0, 100.0, db=3))
    refused(ValueError, ["coeffs", "db"], lambda: spinx.coeffs(30.0, 0.0, 100.0, db=""))


def test_numpy_scalars_and_ints_are_numbers():
    a = spinx.coeffs(np.float64(30.0), np.int64(0), 100)
    b = spinx.coeffs(30.0, 0.0, 100.0)
    assert a == b


@pytest.mark.parametrize("bad", [3, None, 2.5, b"file.toml"])
def test_a_scenario_of_a_wrong_type_is_a_type_error(bad):
    for fn in [spinx.run, spinx.runs, spinx.sweep, spinx.equilibria, spinx.periodic]:
        refused(TypeError, ["scenario"], lambda: fn(bad))


def test_an_empty_scenario_list_is_a_value_error():
    refused(ValueError, ["runs", "scenario"], lambda: spinx.runs([]))


def test_run_options_are_checked_by_name():
    s = scenario()
    refused(TypeError, ["runs", "history"], lambda: spinx.run(s, history="yes"))
    refused(ValueError, ["runs", "history_every"], lambda: spinx.run(s, history=True, history_every=0))
    refused(TypeError, ["runs", "history_every"], lambda: spinx.run(s, history_every=1.5))
    refused(TypeError, ["runs", "backend"], lambda: spinx.run(s, backend=3))
    refused(ValueError, ["runs", "backend"], lambda: spinx.run(s, backend="tpu"))
    refused(TypeError, ["runs", "strict"], lambda: spinx.run(s, strict=1))
    refused(TypeError, ["runs", "db"], lambda: spinx.run(s, db=3))
    refused(TypeError, ["runs", "effects"], lambda: spinx.run(s, effects=[1]))
    refused(ValueError, ["runs", "record", "effects"], lambda: spinx.run(s, record="x"))


@pytest.mark.parametrize(
    "field, value, kind",
    [
        (("run", "duration_s"), math.nan, ValueError),
        (("run", "duration_s"), math.inf, ValueError),
        (("run", "duration_s"), -1.0, ValueError),
        (("run", "duration_s"), "60", TypeError),
        (("run", "duration_s"), None, TypeError),
        (("controls", "rudder"), 1e9, ValueError),
        (("controls", "rudder"), "30", TypeError),
        (("initial", "v_fps"), 0.0, ValueError),
        (("initial", "alpha_deg"), math.nan, ValueError),
        (("cg", "x"), math.inf, ValueError),
        (("cg", "x"), 1e30, ValueError),
        (("run", "durtion_s"), 3.0, ValueError),
        (("run", "window_s"), object(), TypeError),
    ],
)
def test_a_bad_dict_scenario_field_is_named_by_its_path(field, value, kind):
    s = scenario()
    s.setdefault(field[0], {})[field[1]] = value
    msg = refused(kind, [".".join(field)], lambda: spinx.run(s))
    assert "<scenario dict>:" not in msg, msg


def test_sweep_options_are_checked_by_name():
    s = "scenarios/map-rudder-aileron.toml"
    refused(ValueError, ["sweep", "max_runs"], lambda: spinx.sweep(s, max_runs=-1))
    refused(ValueError, ["sweep", "max_runs"], lambda: spinx.sweep(s, max_runs=0))
    refused(TypeError, ["sweep", "max_runs"], lambda: spinx.sweep(s, max_runs="10"))
    refused(TypeError, ["sweep", "batch"], lambda: spinx.sweep(s, batch="3"))
    refused(ValueError, ["sweep", "batch"], lambda: spinx.sweep(s, batch=0))
    refused(TypeError, ["sweep", "record"], lambda: spinx.sweep(s, effects="e.toml", record=3))
    refused(TypeError, ["sweep", "batch"], lambda: spinx.sweep(s, batch=2.0))
    refused(ValueError, ["sweep", "shard"], lambda: spinx.sweep(s, shard="3/2"))
    refused(ValueError, ["sweep", "shard"], lambda: spinx.sweep(s, shard="half"))
    refused(TypeError, ["sweep", "shard"], lambda: spinx.sweep(s, shard=3))
    refused(ValueError, ["sweep", "stop"], lambda: spinx.sweep(s, stop="soon"))
    refused(ValueError, ["sweep", "format"], lambda: spinx.sweep(s, format="xlsx"))
    refused(TypeError, ["sweep", "resume"], lambda: spinx.sweep(s, resume="no"))
    refused(TypeError, ["sweep", "out"], lambda: spinx.sweep(s, out=5))


def test_periodic_and_equilibria_options_are_checked_by_name():
    s = scenario()
    refused(ValueError, ["periodic", "substeps"], lambda: spinx.periodic(s, substeps=0))
    refused(ValueError, ["periodic", "substeps"], lambda: spinx.periodic(s, substeps=10**6))
    refused(TypeError, ["periodic", "substeps"], lambda: spinx.periodic(s, substeps="16"))
    refused(TypeError, ["periodic", "substeps"], lambda: spinx.periodic(s, substeps=True))
    refused(TypeError, ["equilibria", "out"], lambda: spinx.equilibria(s, out=1.5))
    refused(TypeError, ["equilibria", "db"], lambda: spinx.equilibria(s, db=[]))


def test_continuation_arguments_are_checked_by_name():
    s = scenario()
    k = "controls.aileron_with_spin"
    refused(TypeError, ["continuation", "key"], lambda: spinx.continuation(s, 3, 0, 10, 1))
    refused(ValueError, ["continuation", "key"], lambda: spinx.continuation(s, "controls.rudderr", 0, 10, 1))
    refused(ValueError, ["continuation", "key"], lambda: spinx.continuation(s, "initial.alpha_deg", 40, 50, 1))
    refused(TypeError, ["continuation", "step"], lambda: spinx.continuation(s, k, 0, 10, "x"))
    refused(ValueError, ["continuation", "step"], lambda: spinx.continuation(s, k, 0, 10, math.nan))
    refused(ValueError, ["continuation", "step"], lambda: spinx.continuation(s, k, 0, 10, -1))
    refused(ValueError, ["continuation", "step"], lambda: spinx.continuation(s, k, 0, 5, 10))
    refused(ValueError, ["continuation", "start"], lambda: spinx.continuation(s, k, math.inf, 5, 1))
    refused(TypeError, ["continuation", "stop"], lambda: spinx.continuation(s, k, 0, None, 1))
    refused(ValueError, ["continuation", "start", "stop"], lambda: spinx.continuation(s, k, 5, 5, 1))
    refused(TypeError, ["continuation", "cycles"], lambda: spinx.continuation(s, k, 0, 10, 1, cycles="yes"))


def test_boundaries_arguments_are_checked_by_name():
    s = scenario()
    k = "controls.aileron_with_spin"
    refused(TypeError, ["boundaries", "along"], lambda: spinx.boundaries(s, 3, "cg.x"))
    refused(ValueError, ["boundaries", "over"], lambda: spinx.boundaries(s, k, "cg.xx"))
    refused(ValueError, ["boundaries", "along", "over"], lambda: spinx.boundaries(s, k, k))
    refused(ValueError, ["boundaries", "substeps"], lambda: spinx.boundaries(s, k, "cg.x", substeps=0))
    refused(TypeError, ["boundaries", "out"], lambda: spinx.boundaries(s, k, "cg.x", out=2.5))
    # Not a sweep over the keys: the library's message names the flag's key.
    refused(ValueError, ["sweep"], lambda: spinx.boundaries(s, k, "cg.x"))


def test_discover_arguments_are_checked_by_name():
    refused(TypeError, ["discover", "run_dir"], lambda: spinx.discover(3))
    refused(TypeError, ["discover", "run_dir"], lambda: spinx.discover(None))
    refused(ValueError, ["discover", "run_dir"], lambda: spinx.discover([]))
    refused(TypeError, ["discover", "run_dir[1]"], lambda: spinx.discover(["a", 2]))
    refused(ValueError, ["discover", "method"], lambda: spinx.discover("a", method="zz"))
    refused(TypeError, ["discover", "out"], lambda: spinx.discover("a", out=7))
    refused(TypeError, ["discover", "per_record"], lambda: spinx.discover(["a", "b"], per_record="tether"))
    refused(ValueError, ["discover", "shared[0]", "tether"], lambda: spinx.discover(["a", "b"], shared=["tethr"]))
    refused(ValueError, ["discover", "max_effects"], lambda: spinx.discover(["a", "b"], max_effects=0))
    refused(ValueError, ["discover", "suggest"], lambda: spinx.discover(["a", "b"], suggest=-1))


def test_a_method_is_read_as_the_cli_reads_it():
    assert spinx.coeffs(30.0, 0.0, 100.0, method="HY-KAL") == spinx.coeffs(30.0, 0.0, 100.0, method="hykal")


def test_the_database_is_found_from_any_directory_and_a_bad_one_is_named_db(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("SPINX_DB", raising=False)
    assert "Cn" in spinx.coeffs(30.0, 0.0, 100.0)
    msg = refused(ValueError, ["db=", "not a directory"], lambda: spinx.coeffs(30.0, 0.0, 100.0, db=str(tmp_path / "none")))
    assert "--db" not in msg, msg
