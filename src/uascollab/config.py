"""The stages' configuration blocks and their one table of defaults.

A scenario file has one block per stage of the closed loop, each validated by that
stage's pydantic model below; the Python API of each stage
(:class:`~uascollab.planning.PlannerParams`,
:class:`~uascollab.perception.PerceptionParams`, ...) takes its defaults from the same
table, :data:`DEFAULTS`, so a scenario that omits a key and a caller that omits an
argument get the same value.

=============  ==========================  =========================================
block          stage                       keys
=============  ==========================  =========================================
``clock``      the closed loop (sim)       ``dt``, ``max_steps``
``perception`` perception (Sec. IV-A, B)   ``d``, ``n_p``, ``N_p``, ``intention_model``,
                                           ``prior_weight``, ``intention_window``,
                                           ``heat_aligned``
``planner``    planning (Sec. IV-C)        ``n_tau``, ``gamma``, ``c0``, ``c_g``,
                                           ``c_obs``, ``region_margin``,
                                           ``full_state_set``, ``slip``
``safety``     the supervisors and the     ``rule5_supervisor``, ``mns_shield``,
               reachable-set layer         ``mode``, ``v_max``, ``v_floor``, ``gain``,
                                           ``horizon``, ``window``, ``margin_m``,
                                           ``trust_model``
=============  ==========================  =========================================

**Fidelity.** The scenario's top-level ``fidelity`` (``corrected``, the default, or
``paper``) sets every choice where the library departs from the printed equations at
once; each is also a key of its block (``null``/absent: take the preset's value). See
:data:`FIDELITY_PRESETS` and ``docs/simulation.md``. The safety layer's ``mode`` is not a
fidelity switch: its default, ``paper`` (the paper's prediction only), is the paper's
method under both presets; ``reachable`` is an addition (``docs/safety.md``).

>>> DEFAULTS["planner"]["n_tau"], PlannerConfig().n_tau
(20, 20)
>>> resolve_fidelity("paper", PerceptionConfig(), SafetyConfig())["mns_shield"]
False
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, field_validator

#: The defaults of every stage, one table (python-control's ``config.defaults``).
DEFAULTS: dict[str, dict[str, Any]] = {
    "clock": {"dt": 5.0, "max_steps": 200},
    "perception": {"d": 1, "n_p": 10, "N_p": 5, "intention_model": "paper"},
    "planner": {
        "n_tau": 20, "gamma": 0.95, "c0": 50.0, "c_g": -100.0, "c_obs": 1000.0,
        "region_margin": 5, "full_state_set": False, "slip": 0.1,
    },
    "safety": {
        "rule5_supervisor": "current", "mode": "paper", "v_max": 2.5, "v_floor": None,
        "gain": 1.2, "horizon": 3, "window": 5, "margin_m": 0.3, "trust_model": True,
        "viability_steps": 4,
    },
    "walker": {"mns_degree": 1, "distraction": 0.2},
}

Fidelity = Literal["corrected", "paper"]

#: Every departure from the printed equations, per preset (see docs/simulation.md).
#: ``heat_aligned``: MDP layer τ gets the humans predicted for ``k + τ - 1`` (corrected)
#: instead of printed Eq. 22's ``k + τ``. ``prior_weight``: pseudo-count of the α prior
#: (Eq. 15 as printed has none). ``intention_window``: Eq. 17 summed over
#: ``k - N_p + 1 .. k`` (``"current"``) or the printed ``k - N_p .. k - 1``
#: (``"printed"``). ``mns_shield``: never enter a cell a human may occupy next step.
FIDELITY_PRESETS: dict[str, dict[str, Any]] = {
    "corrected": {"heat_aligned": True, "prior_weight": 2.0, "intention_window": "current",
                  "mns_shield": True},
    "paper": {"heat_aligned": False, "prior_weight": 0.0, "intention_window": "printed",
              "mns_shield": False},
}

#: The switches, in the order ``metrics.json`` lists them.
SWITCHES: tuple[str, ...] = ("heat_aligned", "prior_weight", "intention_window", "mns_shield")


#: Largest integer of a stage block (as ``uascollab.scenario.schema.MAX_INT``).
MAX_INT = 2**31 - 1

#: Largest magnitude of a cost weight (``c0``, ``c_g``, ``c_obs``): the planner's costs
#: are sums of weights times occupancies in [0, 1] over a horizon, kept far from float32's
#: overflow (the same bound as ``planning.cost.MAX_HEAT``); ``c0: 1e308`` was accepted.
MAX_COST_WEIGHT = 1.0e12
#: Fastest tracking controller accepted, Hz (flight controllers run their inner loops at
#: 0.5-1 kHz; each tick of a run is kept, ``uascollab.resources``). The scenario's
#: ``uas.control_rate_hz`` bound; a wind's noise is sampled no finer than one period of
#: it (``uascollab.vehicle.config.MIN_GUST_SAMPLE_PERIOD_S``).
MAX_CONTROL_RATE_HZ = 10_000.0
#: Largest Δt accepted, seconds per step (an hour: the paper uses 5 s; at walking speed a
#: person crosses the paper's 50-m grid in under a minute).
MAX_DT_S = 3600.0
#: Largest window of remembered speeds, steps (a ring buffer of ``window × n_humans``
#: floats; a window longer than the run is the whole run).
MAX_SPEED_WINDOW = 10_000
#: Largest human speed accepted, m/s (a social-force walker's desired speed and its
#: spread, and the safety layer's speed bounds): above a person running (people walk at
#: 1.3-1.5 m/s; the shared ETH/UCY pedestrians stay below 2.5 m/s,
#: ``uascollab.perception.reachable``).
MAX_HUMAN_SPEED_M_S = 10.0
#: Largest factor on a human's observed speed, and clearance, of the safety layer.
MAX_SPEED_GAIN, MAX_MARGIN_M = 10.0, 100.0


#: Most values (at any depth) an ``options`` mapping may hold, and its deepest nesting.
MAX_OPTION_VALUES, MAX_OPTION_DEPTH = 10_000, 20


def plain_options(value: dict[str, Any]) -> dict[str, Any]:
    """Check that an ``options`` mapping (a part's own settings) is plain data.

    Strings, booleans, integers, finite floats and ``null``, in lists and mappings with
    text keys: what JSON and every output file can hold. A YAML ``!!binary``, a
    timestamp or ``.inf`` validated and then made the run exit 3 when its metadata was
    written.

    Raises
    ------
    ValueError
        Naming the option's path and what it holds.
    """
    count = 0

    def walk(v: Any, where: str, depth: int) -> None:
        nonlocal count
        count += 1
        if count > MAX_OPTION_VALUES or depth > MAX_OPTION_DEPTH:
            raise ValueError(f"more than {MAX_OPTION_VALUES:,} values or {MAX_OPTION_DEPTH} "
                             "levels of nesting")
        if v is None or isinstance(v, bool | int | str):
            return
        if isinstance(v, float):
            if v != v or v in (float("inf"), float("-inf")):
                raise ValueError(f"{where}: numbers must be finite, got {v}")
            return
        if isinstance(v, list | tuple):
            for i, x in enumerate(v):
                walk(x, f"{where}[{i}]", depth + 1)
            return
        if isinstance(v, dict):
            for k, x in v.items():
                if not isinstance(k, str):
                    raise ValueError(f"{where}: keys must be text, got {k!r}")
                walk(x, f"{where}.{k}" if where else k, depth + 1)
            return
        raise ValueError(f"{where or 'options'}: a plain value (text, number, true/false, "
                         f"null, list or mapping) is needed, got a {type(v).__name__}")

    walk(value, "", 0)
    return value


class StageModel(BaseModel):
    """Base of every stage block: unknown keys are errors, values are finite, frozen.

    Numbers are strict (``StrictFloat``, ``StrictInt``): a boolean (YAML ``true``) or
    a text is not a number, and a float is not an integer.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, str_strip_whitespace=True,
                              allow_inf_nan=False)


def _d(stage: str, key: str) -> Any:
    return DEFAULTS[stage][key]


class ClockConfig(StageModel):
    """The closed loop's clock: Δt and the step budget."""

    dt: StrictFloat = Field(
        _d("clock", "dt"), gt=0, le=MAX_DT_S,
        description="Δt, seconds per discrete step (0 < dt <= 3600; the controller must "
        "tick at least once per step: uas.control_rate_hz * dt >= 1)")
    max_steps: StrictInt = Field(_d("clock", "max_steps"), ge=1, le=MAX_INT,
                                 description="step budget of a run")


class PerceptionConfig(StageModel):
    """Perception of the humans (Sections IV-A, IV-B; Eqs. 13-17, 22)."""

    d: StrictInt = Field(_d("perception", "d"), ge=0, le=MAX_INT,
                   description="MNS degree the estimator assumes (Eq. 14), cells")
    n_p: StrictInt = Field(_d("perception", "n_p"), ge=1, le=MAX_INT,
                     description="distraction window n_p, steps (Eq. 15)")
    N_p: StrictInt = Field(_d("perception", "N_p"), ge=1, le=MAX_INT,
                     description="intention window N_p, steps (Eq. 17)")
    intention_model: str = Field(
        _d("perception", "intention_model"),
        description="a registered intention model (built in: paper, nearest, boltzmann, "
        "heading, ray-voronoi, ray-voronoi-near, ray-exit, logit, logit-time, cv-heading, "
        "extrapolation)",
    )
    intention_options: dict[str, Any] = Field(
        default_factory=dict,
        description="keyword options of the intention model's constructor (e.g. "
        "{sigma: 0.2} for ray-voronoi); window is N_p's and cache the loop's",
    )
    prior_weight: StrictFloat | None = Field(
        None, ge=0, description="pseudo-count of the α prior; null: the fidelity preset's "
        "(corrected 2, paper 0 = Eq. 15 as printed)")
    intention_window: Literal["current", "printed"] | None = Field(
        None, description="Eq. 17 summed over k-N_p+1..k ('current') or the printed "
        "k-N_p..k-1 ('printed'); null: the fidelity preset's")
    heat_aligned: bool | None = Field(
        None, description="MDP layer τ gets the humans predicted for k+τ-1 (true) or "
        "printed Eq. 22's k+τ (false); null: the fidelity preset's")

    @field_validator("intention_options")
    @classmethod
    def _own_options(cls, value: dict[str, Any]) -> dict[str, Any]:
        plain_options(value)
        taken = sorted(set(value) & {"window", "cache", "grid"})
        if taken:
            raise ValueError(f"{', '.join(taken)} cannot be given here (window is "
                             "perception.N_p; cache and grid are the loop's)")
        return value

    @field_validator("intention_model")
    @classmethod
    def _known_model(cls, value: str) -> str:
        from uascollab.perception.factory import intention_model_names
        from uascollab.registry import check_registered

        return check_registered(value, "intention model", intention_model_names())


class PlannerConfig(StageModel):
    """The MDP planner and its baselines (Section IV-C; Eqs. 18-26)."""

    n_tau: StrictInt = Field(_d("planner", "n_tau"), ge=2, le=MAX_INT,
                       description="horizon length n_τ = |K| (>= 2: the last layer is absorbing)")
    gamma: StrictFloat = Field(_d("planner", "gamma"), ge=0, lt=1, description="discount factor γ")
    c0: StrictFloat = Field(_d("planner", "c0"), gt=0, le=MAX_COST_WEIGHT,
                      description="weight of the human occupancy heat map (Eq. 22)")
    c_g: StrictFloat = Field(_d("planner", "c_g"), lt=0, ge=-MAX_COST_WEIGHT,
                       description="cost at the goal cell (Eq. 23), c_g << 0")
    c_obs: StrictFloat = Field(_d("planner", "c_obs"), gt=0, le=MAX_COST_WEIGHT,
                         description="cost at obstacle cells (Eq. 23), c_obs >> 0")
    region_margin: StrictInt = Field(_d("planner", "region_margin"), ge=0, le=MAX_INT,
                               description="cells added around the start-goal box")
    full_state_set: bool = Field(_d("planner", "full_state_set"),
                                 description="use S = (D \\ O) × K instead of S_{i,g}")
    slip: StrictFloat = Field(_d("planner", "slip"), ge=0, lt=1,
                        description="slip probability (stochastic-mdp baseline)")


class SafetyConfig(StageModel):
    """The UAS's supervisors: Rule 5 (Eq. 10), the MNS shield and the safety layer
    against humans who do not move as predicted (``mode: reachable``, an addition to the
    paper; see :mod:`uascollab.sim.safety`)."""

    rule5_supervisor: Literal["current", "synthesized", "off"] = Field(
        _d("safety", "rule5_supervisor"),
        description="'current': the UAS may not enter a workstation while that breaks Rule 5 "
        "now; 'synthesized': the UAS-only supervisor of the Petri net (humans "
        "uncontrollable), which also holds it while humans could still break Rule 5 later; "
        "'off': no Rule-5 supervisor (to measure what it prevents); an unquoted off, "
        "which YAML reads as false, is 'off'",
    )
    mns_shield: bool | None = Field(
        None,
        description="never enter a cell a human may occupy at the next step (an addition to "
        "the paper; planners that ignore the humans, like astar, ignore it); null: the "
        "fidelity preset's (corrected true, paper false)",
    )
    mode: Literal["paper", "reachable"] = Field(
        _d("safety", "mode"),
        description="'paper': the paper's prediction (and the MNS shield if mns_shield); "
        "'reachable': also the humans' short-horizon reachable sets in the cost and a "
        "shield on them that lets the UAS back away",
    )
    v_max: StrictFloat = Field(_d("safety", "v_max"), gt=0, le=MAX_HUMAN_SPEED_M_S,
                               description="cap of a human's speed bound, m/s (<= 10)")
    v_floor: StrictFloat | None = Field(
        _d("safety", "v_floor"), gt=0, le=MAX_HUMAN_SPEED_M_S,
        description="speed bound of a walking human before its motion is seen, m/s "
        "(<= 10); null: (1 + 2 perception.d) cells per step"
    )
    gain: StrictFloat = Field(_d("safety", "gain"), ge=1, le=MAX_SPEED_GAIN,
                              description="factor on the largest observed speed (<= 10)")
    horizon: StrictInt = Field(_d("safety", "horizon"), ge=0, le=MAX_SPEED_WINDOW,
                               description="steps of reachable sets in the cost (<= 10000)")
    window: StrictInt = Field(_d("safety", "window"), ge=1, le=MAX_SPEED_WINDOW,
                              description="steps of observed speeds remembered (<= 10000)")
    margin_m: StrictFloat = Field(
        _d("safety", "margin_m"), ge=0, le=MAX_MARGIN_M,
        description="clearance kept beyond the 0.5-m collision distance, m (<= 100)"
    )
    viability_steps: StrictInt = Field(
        _d("safety", "viability_steps"), ge=0, le=10,
        description="steps of clear moves that must exist after a move for the reachable "
        "shield to prefer it (0: off)",
    )
    trust_model: bool = Field(
        _d("safety", "trust_model"), description="keep the paper's prediction for humans "
        "seen inside it (their reachable sets only once they leave it); false: reachable "
        "sets for every human"
    )

    @field_validator("rule5_supervisor", mode="before")
    @classmethod
    def _unquoted_off(cls, value: Any) -> Any:
        """``rule5_supervisor: off`` as the docs write it: YAML 1.1 reads ``off`` as
        ``false``, which was then refused as "should be 'current', 'synthesized' or 'off'
        (got False)". ``false`` is the one boolean with a meaning here."""
        return "off" if value is False else value


def resolve_fidelity(
    fidelity: str, perception: PerceptionConfig, safety: SafetyConfig
) -> dict[str, Any]:
    """Every fidelity switch's value: the block's when set, else the preset's.

    Returns
    -------
    dict
        ``{"heat_aligned": bool, "prior_weight": float, "intention_window": str,
        "mns_shield": bool}``.
    """
    if fidelity not in FIDELITY_PRESETS:
        raise ValueError(f"fidelity must be one of {sorted(FIDELITY_PRESETS)}, got {fidelity!r}")
    preset = FIDELITY_PRESETS[fidelity]
    given = {"heat_aligned": perception.heat_aligned, "prior_weight": perception.prior_weight,
             "intention_window": perception.intention_window,
             "mns_shield": safety.mns_shield}
    return {k: (preset[k] if given[k] is None else given[k]) for k in SWITCHES}


#: Keys of the old single ``planner:`` block that moved, and where to.
MOVED_PLANNER_KEYS: dict[str, str] = {
    "dt": "clock.dt", "max_steps": "clock.max_steps",
    "d": "perception.d", "n_p": "perception.n_p", "N_p": "perception.N_p",
    "intention_model": "perception.intention_model",
    "rule5_supervisor": "safety.rule5_supervisor", "mns_shield": "safety.mns_shield",
}
