"""The Python package against the command line: the same library, so the same numbers.

Run from the repository root (the database is found at ../shared/gtm-t2 from there):
``pytest python/tests``. With ``$SPINX_BIN`` (the CLI binary, set by .ci/run) the tests also
compare with the CLI's output, bit for bit.
"""

import json
import math
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.io

import spinx

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
BIN = os.environ.get("SPINX_BIN")

# A short left spin of the thesis' run b29r11 (model m2s2, rudder 30 TEL), 10 s.
SHORT = {
    "name": "short",
    "airframe": {"preset": "m2s2"},
    "controls": {"rudder": 30.0, "aileron_left": 0.0, "aileron_right": 0.0, "elevator": 0.0},
    "aero": {"method": "hykal"},
    "initial": {
        "type": "launch",
        "alpha_deg": 50.0,
        "beta_deg": 0.0,
        "v_fps": 60.0,
        "spin_rate_deg_s": -250.0,
    },
    "run": {"duration_s": 10.0, "window_s": 5.0},
}


def small_sweep():
    s = json.loads(json.dumps(SHORT))
    s["name"] = "small-sweep"
    s["sweep"] = {
        "seed": 3,
        "batch": 4,
        "axis": [
            {"key": "controls.rudder", "values": [10.0, 30.0]},
            {"key": "controls.aileron_with_spin", "values": [0.0, 20.0]},
        ],
    }
    return s


@pytest.fixture(autouse=True)
def at_root(monkeypatch):
    monkeypatch.chdir(ROOT)


def cli(*args):
    out = subprocess.run([BIN, *args], capture_output=True, text=True, check=True)
    return out.stdout


def test_coeffs_keys_and_units():
    c = spinx.coeffs(40.0, 5.0, 100.0, p=10.0, r=20.0)
    assert set(c) == {
        "CX", "CY", "CZ", "Cl", "Cm", "Cn",
        "omega_ss_hat", "p_osc_hat", "q_osc_hat", "r_osc_hat", "kalviste_case",
    }
    assert all(math.isfinite(c[k]) for k in ("CX", "CZ", "Cm"))
    # Normal force up at 40 deg angle of attack: CZ negative (z down), nose-down Cm.
    assert c["CZ"] < -1.0 and c["Cm"] < 0.0


@pytest.mark.skipif(BIN is None, reason="SPINX_BIN not set")
def test_coeffs_equal_the_cli_bit_for_bit():
    args = dict(alpha=40.0, beta=5.0, v=100.0, p=10.0, q=-3.0, r=20.0, rudder=30.0,
                aileron_left=5.0, elevator=-2.0)
    py = spinx.coeffs(**args, method="dir", model="m2s2")
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in args.items()]
    ref = json.loads(cli("coeffs", *flags, "--method", "dir", "--model", "m2s2"))
    assert py == ref


def test_a_dict_runs_as_its_toml_file_would(tmp_path):
    toml = SCENARIOS / "b29r11.toml"
    text = toml.read_text().replace("duration_s = 60.0", "duration_s = 10.0").replace(
        "window_s = 30.0", "window_s = 5.0").replace('name = "b29r11"', 'name = "short"')
    f = tmp_path / "short.toml"
    f.write_text(text)
    from_file = spinx.run(f)
    from_dict = spinx.run(SHORT)
    assert from_file == from_dict
    assert from_dict["name"] == "short" and from_dict["method"] == "hykal"
    assert from_dict["direction"] == "left"


def test_history_is_a_dataframe_with_the_csv_columns():
    r = spinx.run(SHORT, history=True, history_every=15)
    h = r["history"]
    assert isinstance(h, pd.DataFrame)
    assert list(h.columns) == [
        "t_s", "x_ft", "y_ft", "z_ft", "u_fps", "v_fps", "w_fps",
        "phi_deg", "theta_deg", "psi_deg", "p_deg_s", "q_deg_s", "r_deg_s",
        "alpha_deg", "beta_deg", "airspeed_fps", "spin_rate_hat",
    ]
    # Every 15th step of 150 Hz: 0.1 s apart, 0 to 10 s.
    assert len(h) == 101
    assert np.allclose(np.diff(h["t_s"]), 0.1)
    # A left spin: negative yaw rate once it is developed.
    assert h["r_deg_s"].iloc[-20:].mean() < 0.0


@pytest.mark.skipif(BIN is None, reason="SPINX_BIN not set")
def test_history_mat_reads_back_in_scipy_as_the_csv(tmp_path):
    f = tmp_path / "short.toml"
    toml = (SCENARIOS / "b29r11.toml").read_text().replace("duration_s = 60.0", "duration_s = 5.0")
    toml = toml.replace("window_s = 30.0", "window_s = 2.0")
    f.write_text(toml.replace('name = "b29r11"', 'name = "short"'))
    cli("run", str(f), "--history", str(tmp_path / "csv"), "--history-every", "5")
    cli("run", str(f), "--history", str(tmp_path / "mat"), "--history-every", "5",
        "--format", "mat")
    csv = pd.read_csv(tmp_path / "csv" / "short.csv")
    mat = scipy.io.loadmat(tmp_path / "mat" / "short.mat")
    for col in csv.columns:
        assert mat[col].shape == (len(csv), 1), col
        assert np.array_equal(mat[col][:, 0], csv[col].to_numpy()), col


def test_runs_of_several_cases_and_run_refuses_them():
    s = json.loads(json.dumps(SHORT))
    s["case"] = [{"name": "a", "controls": {"rudder": 30.0}}, {"name": "b", "controls": {"rudder": 10.0}}]
    out = spinx.runs(s)
    assert [r["name"] for r in out] == ["short/a", "short/b"]
    with pytest.raises(ValueError, match="spinx.runs"):
        spinx.run(s)


def test_sweep_gives_a_dataframe_and_a_mat_file(tmp_path):
    out = tmp_path / "sw"
    df = spinx.sweep(small_sweep(), out, format="mat")
    assert len(df) == 4
    assert sorted(df["controls.rudder"].unique()) == [10.0, 30.0]
    assert set(df["mode"]) <= {"none", "steep_nonoscillatory", "oscillatory", "flat", "erratic", "divergent"}
    mat = scipy.io.loadmat(out / "results.mat", simplify_cells=True)
    # A dotted column is a struct field, named as the CSV has it.
    assert np.array_equal(mat["controls"]["rudder"], df["controls.rudder"].to_numpy())
    assert np.array_equal(mat["mean_alpha_deg"], df["mean_alpha_deg"].to_numpy(), equal_nan=True)
    assert list(mat["mode"]) == list(df["mode"])
    # Without `out`, nothing is left behind.
    again = spinx.sweep(small_sweep())
    pd.testing.assert_frame_equal(again, df)


def test_bad_input_is_a_value_error_with_the_cli_message():
    with pytest.raises(ValueError, match="v must be positive"):
        spinx.coeffs(40.0, 0.0, -5.0)
    with pytest.raises(ValueError, match="finite"):
        spinx.coeffs(float("nan"), 0.0, 100.0)
    with pytest.raises(ValueError, match="method = 'nosuch': unknown blending method"):
        spinx.coeffs(40.0, 0.0, 100.0, method="nosuch")
    with pytest.raises(ValueError, match="unknown blending method"):
        spinx.run({**SHORT, "aero": {"method": "nosuch"}})
    with pytest.raises(ValueError, match="no-such-file.toml"):
        spinx.run("no-such-file.toml")
    with pytest.raises(ValueError, match="use `spinx sweep`|\\[sweep\\]"):
        spinx.run(small_sweep())
    with pytest.raises(ValueError, match="no \\[sweep\\] section"):
        spinx.sweep(SHORT)
    with pytest.raises(ValueError, match="not a directory"):
        spinx.coeffs(40.0, 0.0, 100.0, db="/no/such/db")
    with pytest.raises(TypeError):
        spinx.run(42)


def test_the_readme_python_example_runs(tmp_path):
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert blocks, "README has no ```python block"
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {"__name__": "readme"})


@pytest.mark.skipif(BIN is None, reason="SPINX_BIN not set")
def test_the_readme_matlab_example_names_variables_the_files_hold(tmp_path):
    readme = (ROOT / "docs" / "python-matlab.md").read_text()
    (code,) = re.findall(r"```matlab\n(.*?)```", readme, re.S)
    cli("run", str(SCENARIOS / "b29r11.toml"), "--history", str(tmp_path / "h"),
        "--history-every", "15", "--format", "mat")
    h = scipy.io.loadmat(tmp_path / "h" / "b29r11.mat", simplify_cells=True)
    spinx.sweep(small_sweep(), tmp_path / "map", format="mat")
    m = scipy.io.loadmat(tmp_path / "map" / "results.mat", simplify_cells=True)
    used = re.findall(r"\b([hm])\.(\w+)(?:\.(\w+))?", code)
    assert used
    for var, name, field in used:
        holder = {"h": h, "m": m}[var]
        assert name in holder, f"{var}.{name}"
        if field:
            assert field in holder[name], f"{var}.{name}.{field}"


def test_equilibria_and_continuation_give_the_steady_spins(tmp_path):
    eq = spinx.equilibria(SCENARIOS / "b32r2.toml")
    assert {"case", "alpha_deg", "spin_rate_hat", "stable", "max_re"} <= set(eq.columns)
    # b32r2 (aileron 20 with the spin): a stable steep spin near 20 deg alpha (README).
    steep = eq[(eq["stable"]) & (eq["alpha_deg"] < 30)]
    assert len(steep) >= 1
    assert steep["spin_rate_hat"].abs().between(0.1, 0.3).all()
    branch = spinx.continuation(SCENARIOS / "b32r2.toml", "controls.aileron_with_spin",
                                20.0, 16.0, 2.0, out=tmp_path / "cont")
    assert "controls.aileron_with_spin" in branch.columns
    assert (tmp_path / "cont" / "branch.csv").is_file()


def test_periodic_gives_the_oscillatory_spins_orbit(tmp_path):
    orbits = spinx.periodic(SCENARIOS / "b29r11.toml", out=tmp_path / "p")
    assert (tmp_path / "p" / "periodic.csv").is_file()
    row = orbits.iloc[0]
    # b29r11 (rudder only): a stable period-1 orbit of about 0.6 s (README, Periodic spins).
    assert row["attractor"] == "periodic"
    assert row["returns"] == 1
    assert 0.5 < row["period_s"] < 0.7
    assert row["alpha_min_deg"] < row["alpha_mean_deg"] < row["alpha_max_deg"]
    assert bool(row["stable"]) and row["max_multiplier"] < 1
    with pytest.raises(TypeError, match="substeps"):
        spinx.periodic(SCENARIOS / "b29r11.toml", substeps="4")
    # The orbit continued over the rudder (30 -> 28 deg +TEL): a cycle branch from each end.
    # The steady spins' Hopf point at 28.45 deg lies on a table breakpoint: it starts no
    # branch, and a warning says why.
    with pytest.warns(spinx.SpinxWarning, match="Hopf point .* lies on a table breakpoint"):
        branches, cycles = spinx.continuation(SCENARIOS / "b29r11.toml", "controls.rudder",
                                              30.0, 28.0, 1.0, cycles=True)
    assert "controls.rudder" in branches.columns
    assert {"branch", "controls.rudder", "period_s", "stable", "special"} <= set(cycles.columns)
    assert len(cycles) >= 2 and cycles["returns"].eq(1).all()
    with pytest.raises(TypeError, match="cycles"):
        spinx.continuation(SCENARIOS / "b29r11.toml", "controls.rudder", 30.0, 28.0, 1.0,
                           cycles="yes")


@pytest.mark.skipif(BIN is None, reason="SPINX_BIN not set")
def test_discover_names_the_hidden_aileron_effect(tmp_path):
    run = tmp_path / "run"
    cli("synth", str(SCENARIOS / "measured-b32r2-aileron.toml"), str(run))
    report = spinx.discover(run, out=tmp_path / "report", method="hykal")
    assert report["effect"] == "aileron_effectiveness"
    assert report["verdict"] in {"named", "ambiguous"}
    assert set(report["parameters_ci95"]) == set(report["parameters"])
    with pytest.raises(ValueError, match="no-such-run"):
        spinx.discover(tmp_path / "no-such-run")


@pytest.mark.skipif(BIN is None, reason="SPINX_BIN not set")
def test_discover_on_a_campaign_returns_the_values_per_record(tmp_path):
    # The measured b29r11 with its tether, twice (two launches as alike as can be): the
    # campaign names a tether on each record, and `values` has a row per record.
    first, second = tmp_path / "first", tmp_path / "second"
    cli("synth", str(SCENARIOS / "measured-b29r11-tether.toml"), str(first))
    cli("synth", str(SCENARIOS / "measured-b29r11-tether.toml"), str(second), "--seed", "2")
    report = spinx.discover([first, second], out=tmp_path / "campaign", method="hykal")
    assert [e["effect"] for e in report["effects"]][0] == "tether"
    values = report["values"]
    pulls = values[(values["effect"] == "tether") & (values["parameter"] == "rearward_lb")]
    assert sorted(pulls["record"]) == ["first", "second"]
    assert ((pulls["value"] - 0.23).abs() < 0.2 * 0.23).all()
    assert (tmp_path / "campaign" / "campaign.md").is_file()
    # A record's own tether, with run(record=); a record the file lacks is refused by name.
    effects = tmp_path / "campaign" / "effects.toml"
    short = {"name": "s", "airframe": {"preset": "m2s2"}, "aero": {"method": "hykal"},
             "controls": {"rudder": 30.0, "aileron_left": 0.0, "aileron_right": 0.0,
                          "elevator": 0.0},
             "run": {"duration_s": 2.0, "window_s": 1.0},
             "initial": {"type": "launch", "alpha_deg": 50.0, "v_fps": 60.0,
                         "spin_rate_deg_s": -250.0}}
    assert spinx.run(short, effects=effects, record="second", backend="cpu")["mode"]
    with pytest.raises(ValueError, match="no record `third`"):
        spinx.run(short, effects=effects, record="third", backend="cpu")


def test_coeffs_over_arrays_equal_the_scalar_calls():
    alpha = np.linspace(0.0, 80.0, 7)
    beta = np.array([[0.0], [5.0]])  # broadcasts to (2, 7)
    many = spinx.coeffs(alpha, beta, 100.0, r=20.0, rudder=30.0, method="hykal")
    assert many["CX"].shape == (2, 7)
    for i in range(2):
        for j in range(7):
            one = spinx.coeffs(float(alpha[j]), float(beta[i, 0]), 100.0, r=20.0, rudder=30.0)
            for k in ("CX", "CY", "CZ", "Cl", "Cm", "Cn", "omega_ss_hat"):
                assert many[k][i, j] == one[k], (k, i, j)
    with pytest.warns(spinx.SpinxWarning, match="2 of 3 states lie outside the tables"):
        spinx.coeffs(np.array([-10.0, 20.0, 88.0]), 0.0, 100.0)
    with pytest.raises(ValueError, match="v\\[2\\] = -1.0"):
        spinx.coeffs(np.array([10.0, 20.0, 30.0]), 0.0, np.array([100.0, 100.0, -1.0]))
    with pytest.raises(ValueError, match="finite"):
        spinx.coeffs(np.array([10.0, np.nan]), 0.0, 100.0)


def test_boundaries_give_the_fold_and_the_torus(tmp_path):
    # b32r2's CG map at CG 15% only, along the with-spin aileron 10-17 deg: the steep spin's
    # fold near 12.22 deg and the period-1 orbit's torus bifurcation near 14.65 (README,
    # Boundaries on the maps).
    text = (SCENARIOS / "map-cg-aileron-b32r2.toml").read_text()
    head = text[: text.index("[sweep]")]
    small = head + (
        "[sweep]\nsamples = 1\n[[sweep.axis]]\nkey = \"cg.x\"\nvalues = [15.0]\n"
        "[[sweep.axis]]\nkey = \"controls.aileron_with_spin\"\nstart = 10.0\nstop = 17.0\nstep = 0.5\n"
    )
    path = tmp_path / "cg15.toml"
    path.write_text(small)
    # At 17 deg the run from the map's launch is a steady spin: no cycle branch starts there.
    with pytest.warns(spinx.SpinxWarning, match="no periodic orbit"):
        points, stable = spinx.boundaries(path, "controls.aileron_with_spin", "cg.x", out=tmp_path / "b")
    assert (tmp_path / "b" / "boundaries.csv").is_file()
    steady = points[(points["object"] == "steady") & points["special"].isin(["fold", "end"])]
    assert (abs(steady["controls.aileron_with_spin"] - 12.222) < 1e-3).any()
    torus = points[(points["object"] == "cycle") & (points["special"] == "torus")]
    assert (abs(torus["controls.aileron_with_spin"] - 14.652) < 0.02).any()
    assert set(stable["object"]) == {"steady", "cycle"}


def test_a_dict_schedule_recovers_and_the_dataframe_has_the_recovery_columns(tmp_path):
    s = json.loads(json.dumps(SHORT))
    s["name"] = "recover"
    s["airframe"]["scale"] = 49.0
    # Full rudder against the left spin at 6 s, neutral once the rotation stops.
    s["controls"]["schedule"] = [
        {"after_s": 6.0, "recovery": "rudder-only"},
        {"on": "stopped", "rudder": 0.0},
    ]
    s["recovery"] = {"max_s": 10.0}
    r = spinx.run(s)
    assert r["recovery_input"] == "rudder-only" and r["recovery_rudder"] == -45.0
    assert r["recovered"] is True and 0.0 < r["recovery_turns"] < 3.0
    assert math.isclose(r["full_scale_recovery_s"], 7.0 * r["recovery_s"], rel_tol=1e-5)
    s["sweep"] = {"axis": [{"key": "controls.schedule.0.recovery", "values": ["pare", "rudder-only"]}]}
    df = spinx.sweep(s, tmp_path / "sw")
    assert list(df["recovery_input"]) == ["pare", "rudder-only"]
    assert df["recovered"].dtype == bool
    assert df.loc[1, "recovery_turns"] == pytest.approx(r["recovery_turns"])
    with pytest.raises(ValueError, match="controls.schedule.0.recovery"):
        spinx.run({**s, "controls": {**s["controls"], "schedule": [{"after_s": 6.0, "recovery": "pray"}]}})
