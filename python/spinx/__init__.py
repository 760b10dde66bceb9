"""spinx: six-degree-of-freedom spins of the NASA Generic Transport Model, from Python.

The same library as the ``spinx`` command line, called in process (no subprocess).

Conventions (``../shared/MODEL.md`` of the repository):

* body axes x forward, y right, z down; angles in degrees, rates in deg/s, speeds in ft/s,
  positions in ft (north, east, down), times in s;
* rudder positive trailing edge left (+TEL); ailerons and elevator positive trailing edge
  down (+TED); a right spin has a positive yaw rate;
* ``spin_rate_hat`` is the non-dimensional spin rate Omega b / 2V.

The GTM database is found as the CLI finds it: the ``db`` argument, else ``$SPINX_DB``, else
``../shared/gtm-t2`` or ``./data/gtm-t2`` from the working directory.

Every argument is checked by name before anything runs: a value of the wrong type is a
``TypeError`` (no string is taken for a number), a bad value a ``ValueError`` naming the
function and the argument, or for a dict scenario the field (``run.duration_s``). Errors in
files are ``ValueError`` with the CLI's message; warnings (controls outside the tables, a GPU
fallback) are ``SpinxWarning``.
"""

from __future__ import annotations

import io
import json
import numbers
import os
import tempfile
import warnings
from typing import Any, Mapping, Optional, Sequence, Union

def _ensure_runtime_dir() -> None:
    """Mesa's Vulkan drivers warn on every GPU probe when XDG_RUNTIME_DIR names no private
    directory of ours (batch jobs, containers): give such a process one, as the CLI does."""
    if os.name != "posix":
        return
    d = os.environ.get("XDG_RUNTIME_DIR")
    try:
        st = os.stat(d) if d else None
        if st is not None and st.st_uid == os.getuid() and st.st_mode & 0o077 == 0:
            return
        d = os.path.join(tempfile.gettempdir(), f"spinx-runtime-{os.getuid()}")
        os.makedirs(d, mode=0o700, exist_ok=True)
        if os.stat(d).st_uid == os.getuid():
            os.chmod(d, 0o700)
            os.environ["XDG_RUNTIME_DIR"] = d
    except OSError:
        pass


_ensure_runtime_dir()

from . import _native  # noqa: E402
from . import _check  # noqa: E402

__version__ = _native.__version__

__all__ = [
    "coeffs",
    "run",
    "runs",
    "sweep",
    "equilibria",
    "continuation",
    "periodic",
    "boundaries",
    "discover",
    "SpinxWarning",
    "__version__",
]

Scenario = Union[str, "os.PathLike[str]", Mapping[str, Any]]

_BACKENDS = ("auto", "gpu", "cpu")


class SpinxWarning(UserWarning):
    """A warning from spinx: an input outside the tables, a fallback, a note."""


def _warn(messages: Sequence[str]) -> None:
    for m in messages:
        warnings.warn(m, SpinxWarning, stacklevel=3)


def _source(scenario: Scenario) -> tuple[str, str]:
    """("path", PATH) or ("dict", JSON) for the native module."""
    if isinstance(scenario, Mapping):
        return ("dict", json.dumps(scenario, allow_nan=False))
    if isinstance(scenario, (str, os.PathLike)):
        return ("path", os.fspath(scenario))
    raise TypeError(
        f"a scenario is a path to a TOML file or a dict of its sections, not {type(scenario).__name__}"
    )


def coeffs(
    alpha: float,
    beta: float,
    v: float,
    p: float = 0.0,
    q: float = 0.0,
    r: float = 0.0,
    *,
    method: str = "hykal",
    rudder: float = 0.0,
    aileron_left: float = 0.0,
    aileron_right: float = 0.0,
    elevator: float = 0.0,
    model: Optional[str] = None,
    cg: Optional[Sequence[float]] = None,
    new_lookup: bool = False,
    symmetric_rotary: bool = False,
    clamp: bool = False,
    osc_through_zero: bool = False,
    strict: bool = False,
    db: Optional[Union[str, "os.PathLike[str]"]] = None,
) -> dict:
    """The blended aerodynamic model at one state, as ``spinx coeffs``.

    Parameters
    ----------
    alpha, beta : angle of attack and sideslip, deg.
    v : airspeed, ft/s (positive).
    p, q, r : body roll, pitch and yaw rates, deg/s.
    method : blending method: ``dir``, ``hykal``, ``kal2d``, ``exrr``, ``foo`` or ``rbo``.
    rudder : deg, +TEL.  aileron_left, aileron_right, elevator : deg, +TED.
    model : free-spin model preset for CG and geometry (``target``, ``m1s9``, ``m2s2``,
        ``m2s4``); default ``target`` (CG at 25% MAC).
    cg : (x, y, z) in percent MAC, with the free-spin model's geometry.
    new_lookup, symmetric_rotary, clamp, osc_through_zero : the thesis' model options.
    strict : raise ``ValueError`` for controls outside the tables instead of warning.
    db : the database directory.

    Returns
    -------
    dict with ``CX CY CZ Cl Cm Cn`` (body axes, about the CG), the rate split
    ``omega_ss_hat p_osc_hat q_osc_hat r_osc_hat`` (non-dimensional) and ``kalviste_case``.

    Arrays: where any of ``alpha beta v p q r`` is an array (numpy broadcasting), the model
    is built once and evaluated at every state; each value of the dict is then a numpy array
    of the broadcast shape (``kalviste_case`` NaN where the method has none).
    """
    fn = "coeffs"
    ck = _check
    method = ck.method(fn, "method", method)
    controls = {}
    for name, x in (("rudder", rudder), ("aileron_left", aileron_left),
                    ("aileron_right", aileron_right), ("elevator", elevator)):
        controls[name] = ck.number(fn, name, x, lo=-90.0, hi=90.0, unit="deg")
    model = ck.optional_text(fn, "model", model, list(_native.PRESETS))
    if cg is not None:
        if isinstance(cg, (str, bytes)) or not isinstance(cg, Sequence) and not hasattr(cg, "__len__"):
            raise TypeError(f"coeffs: cg must be a sequence (x, y, z) of numbers, not {type(cg).__name__}")
        cg = list(cg)
        if len(cg) != 3:
            raise ValueError(f"coeffs: cg must have 3 values (x, y, z in percent MAC), got {len(cg)}")
        cg = [ck.number(fn, f"cg[{i}]", c, lo=-200.0, hi=200.0, unit="percent MAC") for i, c in enumerate(cg)]
    for name, x in (("new_lookup", new_lookup), ("symmetric_rotary", symmetric_rotary),
                    ("clamp", clamp), ("osc_through_zero", osc_through_zero), ("strict", strict)):
        ck.flag(fn, name, x)
    db = ck.optional_path(fn, "db", db)
    names = ("alpha", "beta", "p", "q", "r", "v")
    state = (alpha, beta, p, q, r, v)
    scalar = all(isinstance(x, numbers.Real) and not isinstance(x, bool) for x in state)
    if scalar:
        for name, x in zip(names, state):
            ck.number(fn, name, x, positive=(name == "v"))
    else:
        import numpy as np

        arrays = []
        for name, x in zip(names, state):
            if isinstance(x, (str, bytes, bool)) or x is None:
                raise TypeError(f"coeffs: {name} must be a number or an array of numbers, not {type(x).__name__} ({x!r})")
            try:
                a = np.asarray(x)
            except Exception as e:  # ragged lists
                raise ValueError(f"coeffs: {name} is not an array of numbers: {e}") from None
            if a.dtype.kind not in "iuf":
                raise TypeError(f"coeffs: {name} must hold numbers, not {a.dtype} values")
            a = a.astype(float)
            if a.size == 0:
                raise ValueError(f"coeffs: {name} is an empty array")
            def first(bad):
                i = tuple(int(k) for k in np.argwhere(bad)[0])
                return f"{name}[{', '.join(map(str, i))}] = {a[i]}"

            if not np.isfinite(a).all():
                raise ValueError(f"coeffs: {name} must be finite everywhere: {first(~np.isfinite(a))}")
            if name == "v" and not (a > 0).all():
                raise ValueError(f"coeffs: v must be positive everywhere (ft/s): {first(~(a > 0))}")
            arrays.append(a)
        try:
            np.broadcast_shapes(*[a.shape for a in arrays])
        except ValueError:
            shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrays))
            raise ValueError(f"coeffs: the state arrays do not broadcast to one shape: {shapes}") from None
    request = {
        "alpha": alpha,
        "beta": beta,
        "v": v,
        "p": p,
        "q": q,
        "r": r,
        "method": method,
        **controls,
        "model": model,
        "cg": cg,
        "new_lookup": new_lookup,
        "symmetric_rotary": symmetric_rotary,
        "clamp": clamp,
        "osc_through_zero": osc_through_zero,
        "strict": strict,
        "db": db,
    }
    if not scalar:
        arrays = np.broadcast_arrays(*[arrays[names.index(n)] for n in ("alpha", "beta", "p", "q", "r", "v")])
        shape = arrays[0].shape
        flat = np.stack([a.ravel() for a in arrays], axis=-1)
        for k, a in zip(("alpha", "beta", "p", "q", "r", "v"), flat[0] if len(flat) else [0.0] * 6):
            request[k] = float(a)
        text = json.dumps(request, allow_nan=False)
        keys, values, notes = _native.coeffs_many(text, flat.ravel().tolist())
        _warn(notes)
        table = np.asarray(values, dtype=float).reshape(-1, len(keys))
        return {k: table[:, i].reshape(shape) for i, k in enumerate(keys)}
    for name, x in zip(names, state):
        request[name] = float(x)
    text = json.dumps(request, allow_nan=False)
    result, notes = _native.coeffs(text)
    _warn(notes)
    return json.loads(result)


def runs(
    scenario: Union[Scenario, Sequence[Scenario]],
    *,
    history: bool = False,
    history_every: int = 1,
    db: Optional[Union[str, "os.PathLike[str]"]] = None,
    effects: Optional[Union[str, "os.PathLike[str]"]] = None,
    strict: bool = False,
    backend: Optional[str] = None,
    record: Optional[str] = None,
) -> list:
    """Every run of one scenario (or of a list of them), as ``spinx run --json``.

    Parameters
    ----------
    scenario : a TOML file's path, a dict of its sections (``{"aero": {"method": "hykal"},
        "initial": {...}, "run": {"duration_s": 60}}``), or a list of them. Not a sweep (see
        ``sweep``).
    history : also return each run's time history, as a ``pandas.DataFrame`` under
        ``"history"`` (the columns of ``spinx run --history``: ``t_s``, ``x_ft y_ft z_ft``
        north-east-down, ``u_fps v_fps w_fps``, ``phi_deg theta_deg psi_deg``,
        ``p_deg_s q_deg_s r_deg_s``, ``alpha_deg beta_deg airspeed_fps spin_rate_hat``).
    history_every : keep every N-th RK4 step (1 = 150 Hz).
    db : the database directory (overrides the scenario's ``db``).
    effects : an effects overlay file (such as the effects.toml of ``spinx discover``).
    record : with ``effects``: the record of a campaign's overlay whose own values
        (``[records.NAME]``) join the shared ones.
    strict : raise ``ValueError`` for controls outside the tables instead of warning.
    backend : ``auto``, ``gpu`` or ``cpu`` (default ``$SPINX_BACKEND``, else auto; a history
        is recorded on the CPU).

    Returns
    -------
    list of dicts, one per run, in order: ``name``, ``method``, ``mode`` (``none``,
    ``steep_nonoscillatory``, ``oscillatory``, ``flat``, ``erratic``, ``divergent``, ``no_start``),
    ``direction`` (``left``/``right``/None), the window means and RMS (``mean_alpha_deg``,
    ``mean_spin_rate_hat``, ``mean_sec_per_turn``, ``mean_v_fps``, ...), ``turns``, and
    ``divergence`` when the run diverged.
    """
    fn = "runs"
    items = _check.scenarios(fn, "scenario", scenario)
    _check.flag(fn, "history", history)
    _check.integer(fn, "history_every", history_every, lo=1)
    _check.flag(fn, "strict", strict)
    db = _check.optional_path(fn, "db", db)
    effects = _check.optional_path(fn, "effects", effects)
    record = _check.optional_text(fn, "record", record)
    if record is not None and effects is None:
        raise ValueError(f"{fn}: record = {record!r} chooses a record of an effects file: give effects")
    backend = _check.optional_text(fn, "backend", backend, _BACKENDS)
    sources = [_source(s) for s in items]
    options = {
        "db": db,
        "effects": effects,
        "record": record,
        "strict": strict,
        "history_every": history_every if history else 0,
        "backend": backend,
    }
    result, notes, _backend_line = _native.run(sources, json.dumps(options))
    _warn(notes)
    out = json.loads(result)
    for r in out:
        text = r.pop("history_csv", None)
        if text is not None:
            import pandas

            r["history"] = pandas.read_csv(io.StringIO(text))
    return out


def run(scenario: Scenario, **kwargs: Any) -> dict:
    """The one run of a scenario, as ``spinx run --json``; see ``runs`` for the arguments
    and the keys. A scenario with several cases is a ``ValueError``: use ``runs``."""
    out = runs(scenario, **kwargs)
    if len(out) != 1:
        names = ", ".join(r["name"] for r in out)
        raise ValueError(f"the scenario has {len(out)} runs ({names}): use spinx.runs() for several")
    return out[0]


def sweep(
    scenario: Scenario,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    db: Optional[Union[str, "os.PathLike[str]"]] = None,
    shard: Optional[str] = None,
    resume: bool = False,
    strict: bool = False,
    effects: Optional[Union[str, "os.PathLike[str]"]] = None,
    backend: Optional[str] = None,
    max_runs: Optional[int] = None,
    record: Optional[str] = None,
    stop: Optional[str] = None,
    batch: Optional[int] = None,
    format: str = "csv",
):
    """A sweep, as ``spinx sweep``: one row per run, as a ``pandas.DataFrame``.

    Parameters
    ----------
    scenario : a sweep scenario (with a ``[sweep]`` section): a path or a dict.
    out : the output directory (``results.csv``, ``summary.json``, ``sweep.json``, and
        ``results.mat`` under ``format="mat"``); default: a temporary directory, removed
        once the table is read.
    shard : ``"K/N"`` or ``"auto"`` (the Slurm or Kubernetes array task's slice).
    resume : continue an interrupted sweep in ``out``.
    max_runs, stop (``duration``/``settled``), batch, backend, db, effects, record, strict : as
        the CLI flags of the same names.

    Returns
    -------
    pandas.DataFrame with the columns of ``results.csv``: the inputs of each run (controls
    in deg, CG in % MAC, the launch state), every swept axis by its dotted name (e.g.
    ``controls.rudder``), and the characteristics (``mode``, ``direction``,
    ``mean_alpha_deg``, ``mean_spin_rate_hat``, ...).
    """
    import pandas

    fn = "sweep"
    _check.scenario(fn, "scenario", scenario)
    out = _check.optional_path(fn, "out", out)
    db = _check.optional_path(fn, "db", db)
    shard = _check.shard(fn, "shard", shard)
    _check.flag(fn, "resume", resume)
    _check.flag(fn, "strict", strict)
    effects = _check.optional_path(fn, "effects", effects)
    record = _check.optional_text(fn, "record", record)
    if record is not None and effects is None:
        raise ValueError(f"{fn}: record = {record!r} chooses a record of an effects file: give effects")
    backend = _check.optional_text(fn, "backend", backend, _BACKENDS)
    max_runs = _check.optional_integer(fn, "max_runs", max_runs, lo=1)
    stop = _check.optional_text(fn, "stop", stop, ("duration", "settled"))
    batch = _check.optional_integer(fn, "batch", batch, lo=1)
    format = _check.text(fn, "format", format, ("csv", "mat"))
    kind, value = _source(scenario)
    options = {
        "db": db,
        "shard": shard,
        "resume": resume,
        "strict": strict,
        "effects": effects,
        "record": record,
        "backend": backend,
        "max_runs": max_runs,
        "stop": stop,
        "batch": batch,
        "format": format,
    }

    def go(directory: str):
        options["out"] = directory
        path, notes, _backend_line = _native.sweep(kind, value, json.dumps(options))
        _warn(notes)
        # Text columns stay text; an empty cell (no characteristic) is NaN.
        return pandas.read_csv(path)

    if out is not None:
        return go(out)
    with tempfile.TemporaryDirectory(prefix="spinx-sweep-") as d:
        return go(os.path.join(d, "out"))


def _in_dir(out, fn):
    """fn(directory): in `out`, or in a temporary directory removed afterwards."""
    if out is not None:
        return fn(os.fspath(out))
    with tempfile.TemporaryDirectory(prefix="spinx-") as d:
        return fn(d)


def equilibria(
    scenario: Scenario,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    db: Optional[Union[str, "os.PathLike[str]"]] = None,
):
    """The steady spins of every run of a scenario, as ``spinx equilibria``.

    Returns a ``pandas.DataFrame``, one row per steady spin (``equilibria.csv``): the run
    (``case``, ``method``), the steady state (``alpha_deg``, ``beta_deg``, ``spin_rate_hat`` =
    Omega b/2V, ``direction``, ``v_fps``, ``sec_per_turn``, body rates ``p_deg_s q_deg_s
    r_deg_s``, ``theta_deg``, ``phi_deg``, ``path_from_vertical_deg``, ``helix_radius_ft``),
    its stability (``stable``, ``max_re`` the largest real part of the eigenvalues in 1/s,
    ``eigenvalues``) and the ``residual``. ``out`` keeps the files.
    """
    import pandas

    fn = "equilibria"
    _check.scenario(fn, "scenario", scenario)
    out = _check.optional_path(fn, "out", out)
    db = _check.optional_path(fn, "db", db)
    kind, value = _source(scenario)

    def go(d: str):
        options = {"out": d, "db": db}
        path, _branch, notes = _native.equilibria(kind, value, json.dumps(options))
        _warn(notes)
        return pandas.read_csv(path)

    return _in_dir(out, go)


def periodic(
    scenario: Scenario,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    db: Optional[Union[str, "os.PathLike[str]"]] = None,
    substeps: Optional[int] = None,
):
    """What every run of a scenario settles into, and the periodic orbit it reached, as
    ``spinx periodic``.

    Returns a ``pandas.DataFrame``, one row per orbit (``periodic.csv``): the run (``case``,
    ``method``), its ``attractor`` (``steady``, ``periodic``, ``torus``, ``chaotic`` or
    ``divergent``), which ``orbit`` the row is (``attractor``, or ``period_1`` nearby), and the
    orbit: ``returns`` (section returns per period), ``period_s``, ``alpha_min_deg``,
    ``alpha_mean_deg``, ``alpha_max_deg``, ``beta_mean_deg``, ``spin_rate_hat`` (the mean
    Omega b/2V), ``v_fps``, ``sec_per_turn``, ``direction``, the Floquet ``multipliers`` (a JSON
    list of [re, im]), ``max_multiplier`` (the largest modulus but the trivial one's),
    ``trivial_multiplier_error``, ``stable``, ``residual``, ``step_s`` and
    ``section_alpha_deg``. A run with no orbit has one row with the orbit's fields empty.
    ``substeps``: RK4 steps of an orbit per step of the run (default 16). ``out`` keeps the
    files.
    """
    import pandas

    fn = "periodic"
    _check.scenario(fn, "scenario", scenario)
    out = _check.optional_path(fn, "out", out)
    db = _check.optional_path(fn, "db", db)
    substeps = _check.optional_integer(fn, "substeps", substeps, lo=1, hi=64)
    kind, value = _source(scenario)

    def go(d: str):
        options = {"out": d, "db": db, "substeps": substeps}
        path, notes = _native.periodic(kind, value, json.dumps(options))
        _warn(notes)
        return pandas.read_csv(path)

    return _in_dir(out, go)


def continuation(
    scenario: Scenario,
    key: str,
    start: float,
    stop: float,
    step: float,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    db: Optional[Union[str, "os.PathLike[str]"]] = None,
    cycles: bool = False,
):
    """Each steady spin continued over ``key`` (a sweep axis key such as
    ``"controls.aileron_with_spin"``, in its unit) from ``start`` to ``stop`` in steps of
    ``step`` (positive, whichever way ``stop`` lies), as
    ``spinx equilibria --continue``. Returns the branches (``branch.csv``) as a
    ``pandas.DataFrame``: the run, the branch, the point, the parameter, the steady spin and
    its stability; folds and Hopf points are marked. ``out`` keeps the files (with
    ``bifurcation.png``).

    With ``cycles=True`` the periodic orbits (oscillatory spins) the runs reach at either end
    are continued too, and the answer is ``(branches, cycles)``: ``cycles`` the
    ``cycles.csv`` DataFrame (the run, the cycle branch, the point, the parameter, the orbit's
    fields as in ``periodic``, and ``special``: fold, period_doubling, torus, homoclinic).
    """
    import pandas

    fn = "continuation"
    _check.scenario(fn, "scenario", scenario)
    key = _check.axis_key(fn, "key", key)
    if key.startswith("initial."):
        raise ValueError(
            f"continuation: key = {key!r}: a steady spin does not depend on the launch state "
            "(it only picks which spin a run enters); continue a control, CG, airframe, aero "
            "or effects key"
        )
    start = _check.number(fn, "start", start)
    stop = _check.number(fn, "stop", stop)
    step = _check.number(fn, "step", step, positive=True)
    if start == stop:
        raise ValueError(f"continuation: start and stop are both {start}: give a range")
    if step > abs(stop - start):
        raise ValueError(
            f"continuation: step = {step} is larger than the range {start}..{stop}; a branch "
            f"needs several points (try step = {abs(stop - start) / 20:g})"
        )
    out = _check.optional_path(fn, "out", out)
    db = _check.optional_path(fn, "db", db)
    _check.flag(fn, "cycles", cycles)
    kind, value = _source(scenario)

    def go(d: str):
        options = {
            "out": d,
            "db": db,
            "continuation": [key, start, stop, step],
            "cycles": cycles,
        }
        _eq, branch, notes = _native.equilibria(kind, value, json.dumps(options))
        _warn(notes)
        branches = pandas.read_csv(branch)
        if cycles:
            return branches, pandas.read_csv(os.path.join(d, "cycles.csv"))
        return branches

    return _in_dir(out, go)


def boundaries(
    scenario: Scenario,
    along: str,
    over: str,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    db: Optional[Union[str, "os.PathLike[str]"]] = None,
    substeps: Optional[int] = None,
):
    """A map's predicted mode boundaries, as ``spinx boundaries``: along the map scenario's
    grid key ``along``, at each grid value of ``over``, the special points of the steady spins
    and periodic orbits that begin or end a stable one.

    Returns two ``pandas.DataFrame``: the boundary points (``boundaries.csv``: ``case``, the
    other grid axes, the ``over`` and ``along`` keys, ``object`` (``steady`` or ``cycle``),
    ``special`` (``fold``, ``hopf``, ``period_doubling``, ``torus``, or ``end`` where the
    branch was lost), ``mode`` of the stable side, ``returns``, ``alpha_deg``), and the
    stretches over which each attractor is stable (``stable.csv``: ``object``, ``mode``,
    ``returns``, ``from``, ``to``). ``substeps``: RK4 steps of an orbit per step of the run
    (default 4). ``out`` keeps the files (draw them with ``spinx map --boundaries``).
    """
    import pandas

    fn = "boundaries"
    _check.scenario(fn, "scenario", scenario)
    along = _check.axis_key(fn, "along", along)
    over = _check.axis_key(fn, "over", over)
    if along == over:
        raise ValueError(f"{fn}: along and over are both {along!r}: give the map's two keys")
    out = _check.optional_path(fn, "out", out)
    db = _check.optional_path(fn, "db", db)
    substeps = _check.optional_integer(fn, "substeps", substeps, lo=1, hi=64)
    kind, value = _source(scenario)

    def go(d: str):
        options = {"out": d, "db": db, "along": along, "over": over, "substeps": substeps}
        b, s, notes = _native.boundaries(kind, value, json.dumps(options))
        _warn(notes)
        return pandas.read_csv(b), pandas.read_csv(s)

    return _in_dir(out, go)


def discover(
    run_dir: Union[str, "os.PathLike[str]", Sequence[Union[str, "os.PathLike[str]"]]],
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    method: Optional[str] = None,
    db: Optional[Union[str, "os.PathLike[str]"]] = None,
    per_record: Sequence[str] = (),
    shared: Sequence[str] = (),
    max_effects: Optional[int] = None,
    suggest: int = 0,
):
    """The effect the model misses in a measured free-spin run, as ``spinx discover``.

    ``run_dir`` is a run directory (``run.toml`` and ``measured.csv``), or a list of them:
    a campaign, fitted in one regression (each effect shared by every record or, like the
    tether, with its own value on each; up to four effects). Reports go to ``out`` (default
    ``RUN_DIR/discover``; for a campaign, ``campaign`` beside the first record). For one run,
    returns its ``report.json`` as a dict: ``effect``, ``parameters`` with ``parameters_se``
    and ``parameters_ci95``, ``verdict`` (``named``, ``ambiguous``, ``none`` or
    ``unexplained``), ``runner_up``, and the RMS gaps before and after. For a campaign, its
    ``report.json`` (``effects``, ``estimates``, ``records`` with the RMS gaps, ``verdict``,
    ``ambiguous``) with ``values``: the estimates as a ``pandas.DataFrame``, one row per
    parameter and record (``record`` None for a shared effect). A campaign also takes
    ``per_record`` and ``shared`` (effect names whose scope to change), ``max_effects`` (1-8,
    default 4) and ``suggest`` (rank that many candidate next records per ambiguity, under
    ``suggestions``).
    """
    fn = "discover"
    several = isinstance(run_dir, (list, tuple))
    if several and not run_dir:
        raise ValueError("discover: run_dir is an empty list: give at least one run directory")
    dirs = [
        _check.path(fn, f"run_dir[{i}]" if several else "run_dir", d)
        for i, d in enumerate(run_dir if several else [run_dir])
    ]
    method = None if method is None else _check.method(fn, "method", method)
    out = _check.optional_path(fn, "out", out)
    db = _check.optional_path(fn, "db", db)
    effects = list(_native.EFFECTS)

    def names(arg: str, x: Any) -> list:
        if isinstance(x, str) or not isinstance(x, (list, tuple)):
            raise TypeError(f"{fn}: {arg} must be a list of effect names, not {_check._kind(x)} ({x!r})")
        return [_check.text(fn, f"{arg}[{i}]", e, effects) for i, e in enumerate(x)]

    per_record = names("per_record", per_record)
    shared = names("shared", shared)
    max_effects = _check.optional_integer(fn, "max_effects", max_effects, lo=1, hi=len(effects))
    suggest = _check.integer(fn, "suggest", suggest, lo=0)
    options = {"db": db, "method": method, "out": out, "per_record": per_record,
               "shared": shared, "max_effects": max_effects, "suggest": suggest}
    reports, notes = _native.discover(dirs, json.dumps(options))
    _warn(notes)
    out_list = json.loads(reports)
    if len(dirs) == 1:
        return out_list if several else out_list[0]
    # A campaign: every named effect's parameters, shared ones once and per-record ones for
    # each record, one row each.
    import pandas

    report = out_list[0]
    report["values"] = pandas.DataFrame(
        report["estimates"],
        columns=["effect", "record", "parameter", "value", "se", "ci95"],
    )
    return report
