"""``optform demo``: the paper's headline scenario ([P] Fig 16) end to end, with the
communication saving stated as a front.

Four vehicles take a diamond of radius R = 2 m that moves along a sawtooth path
([P] 5; 15 s legs, ring graph, displacement law, K = 0.5):

1. optimal slot assignment at t = 0 ([P] eqs 51-56; squared-distance cost);
2. fronts of surfacings against error (:func:`optform.analysis.compare_schedules`):
   every rule of :mod:`optform.comm` over its documented parameter grid (sigma, the
   dead band epsilon, kappa for the promise rule), the common period over its periods
   (worst over 8 phase offsets), and the oracle when one is registered, all under one
   information model (``INFORMATION_MODEL``: held velocity, every scheme surfaces at the
   turns); every rule point's verdict from :func:`optform.analysis.certify_trigger`;
3. the same fronts on two scenario classes where activity is uneven: one vehicle
   displaced by R from a converged formation, and a formation that holds still for 25 s
   after each 15 s leg (:class:`optform.formation.Waypoints`). Under an information
   model in which every scheme surfaces at the turns (or knows the plan), a path enters
   the error dynamics only through its break times: holding still changes the fronts
   only by the breaks it removes;
4. unicycles (speed in [0, 1.5] m/s, |omega| <= 1 rad/s, Kanayama law) chasing the
   references of the headline rule at the design precision (its certified front point
   nearest 1 % of R).

The headline (JSON ``headline``) is the best CERTIFIED rule that needs no listening:
the median over the error range both fronts cover of (surfacings of the best schedule
front) / (surfacings of the rule's certified front) at equal error, with the range of
that ratio; the table adds its value at three named error levels (0.5 %, 1 % and 5 %
of R) for every rule family and class.

What it shows (60 s; the JSON holds every number). The rules available in this
version are DFJ, its dynamic variant, the z-drift rule (these three need listening:
neighbours surface with a vehicle that triggers) and the hub rule (no listening);
every point of their grids is CERTIFIED. Against the best schedule front (the common
period that also surfaces at the turns, worst of 8 phases; ``N floor(T/tau*) = 300``
surfacings is its floor):

* the headline, the hub rule (no listening): median saving 1.41x over the errors both
  fronts reach (2.1e-4 to 0.11 m; from 0.41x, where only its runs without a dead band
  reach the error, to 2.12x; fewer surfacings on 87 % of the range); 1.52x at 1 cm,
  1.64x at 2 cm, 1.89x at 10 cm. The 2x target is not met;
* the z-drift rule (listening) 2.81x at the median (3.4x-3.8x at the three levels);
  DFJ 0.82x and the dynamic rule 0.81x: a schedule is cheaper for them;
* one vehicle displaced by R: the hub rule 1.55x (fewer surfacings on the whole
  range), the z-drift rule 1.85x; holding still 25 s after each leg changes nothing
  but the breaks (1.42x, 2.87x): under this information model a path enters the error
  dynamics only through its break times.

Why the schedule is hard to beat here: over 5 decades of error its front only falls
from 372 to 316 surfacings (its stability floor plus the turns), while a rule's
dead band sets its error; the saving comes from the dead band (an idle fleet stops
surfacing) and is limited by the price of not listening.
"""

from __future__ import annotations

import math
import os
import sys
import time
import warnings

import numpy as np

import optform
from optform.analysis import EPSILON_FRACTION, compare_schedules
from optform.formation import Formation, Sawtooth, Waypoints, diamond
from optform.graphs import ring
from optform.sim import loops_cached, precompile

from ._common import plt, prepare_out, write_outputs

GAIN = 0.5
RADIUS = 2.0
#: the design dead band (m): EPSILON_FRACTION (1 %) of the diamond's radius
EPSILON = EPSILON_FRACTION * RADIUS
PATH = Sawtooth(speed=0.5, amplitude=4.0, leg=15.0)
#: the sawtooth's corners visited at the sawtooth's speed (15 s legs), holding still 25 s
#: at each: breaks at 15, 40, 55 s (the sawtooth's at 15, 30, 45, 60 s)
DWELL_PATH = Waypoints(points=((0.0, 0.0), (7.5, 4.0), (15.0, 0.0), (22.5, 4.0)),
                       speed=float(np.hypot(7.5, 4.0) / 15.0), dwell=25.0)
#: every scheme under one information model (``"plan"`` once vehicles can apply the plan)
INFORMATION_MODEL = "turns"
#: assumed time a vehicle spends at the surface per surfacing (s)
SURFACE_TIME = 0.1
VEHICLES = {"s_min": 0.0, "s_max": 1.5, "omega_max": 1.0, "dt": 0.02,
            "controller": {"kind": "kanayama"}, "offset": [-0.5, -0.5]}
#: certify_trigger's options for every rule point: its proof decides; 4 seeded Monte
#: Carlo runs per point try to falsify it (some 600 over the grid)
CERTIFY_OPTIONS = {"trials": 4, "horizon": 30.0, "rng": 0}
#: the scenario classes: name -> builder(horizon)
CLASSES = ("uniform transient ([P] Fig 16)", "one vehicle displaced by R",
           "holds still 25 s after each 15 s leg")
HEADLINE_CLASS = CLASSES[0]


def headline_scenario(horizon: float, communication=None, vehicles=None) -> optform.Scenario:
    """[P] Fig 16 set-up (diamond of radius 2 on a sawtooth, ring graph, K = 0.5)."""
    rng = np.random.default_rng(16)
    return optform.Scenario(
        topology=ring(4), formation=Formation(diamond(RADIUS), PATH),
        initial=rng.uniform(-5, 5, (4, 2)) + [-3.0, -3.0], law="displacement", gain=GAIN,
        communication=communication or optform.comm.HubPromise(), horizon=horizon,
        samples=int(horizon * 10) + 1, seed=16, name="demo_fig16",
        assignment={"cost": "sqeuclidean"}, vehicles=vehicles)


def displaced_scenario(horizon: float) -> optform.Scenario:
    """The same formation and path, every vehicle in its slot except vehicle 1,
    displaced by R along x: activity concentrated on one vehicle and its neighbours."""
    form = Formation(diamond(RADIUS), PATH)
    x0 = form.positions(0.0).copy()
    x0[0, 0] += RADIUS
    return optform.Scenario(topology=ring(4), formation=form, initial=x0, gain=GAIN,
                            horizon=horizon, samples=int(horizon * 10) + 1,
                            name="demo_displaced")


def dwell_scenario(horizon: float) -> optform.Scenario:
    """[P] Fig 16's start (the same initial positions and assignment) on a path that holds
    still for 25 s at each corner (:data:`DWELL_PATH`): activity uneven in time."""
    base = headline_scenario(horizon)
    return base.replace(formation=Formation(diamond(RADIUS), DWELL_PATH), name="demo_dwell")


_BUILDERS = {CLASSES[0]: headline_scenario, CLASSES[1]: displaced_scenario,
             CLASSES[2]: dwell_scenario}


def class_scenario(name: str, horizon: float) -> optform.Scenario:
    """The scenario of class ``name`` (:data:`CLASSES`)."""
    return _BUILDERS[name](horizon)


def _compile_set() -> list:
    """One short scenario per compiled loop the demo uses (the heaviest first)."""
    from optform.comm import (
        DFJ,
        TRIGGER_RULES,
        CommonPeriod,
        DynamicDFJ,
        HubPromise,
        PeriodicWithBreaks,
        ZDrift,
    )

    models = [DFJ(), DynamicDFJ(), HubPromise(), ZDrift(), CommonPeriod(0.5),
              PeriodicWithBreaks(0.5, breaks=(0.5,))]
    models += [TRIGGER_RULES.get(n)() for n in ("promise", "oracle") if n in TRIGGER_RULES]
    return [headline_scenario(1.0, communication=m) for m in models]


def comparison(name: str, horizon: float, verdicts: dict | None = None, executor=None):
    """The fronts of one scenario class (verdicts shared through ``verdicts``; the runs
    kept for the headline class, whose error panel draws two of them)."""
    return compare_schedules(class_scenario(name, horizon), certify_options=CERTIFY_OPTIONS,
                             information_model=INFORMATION_MODEL, verdicts=verdicts,
                             executor=executor, keep_results=name == HEADLINE_CLASS)


def design_point(cmp, family: str):
    """The certified front point of ``family`` whose error is nearest (in log) to the
    "1 % R" level, or None."""
    front = cmp.front(family, certified=True)
    if front.empty:
        return None
    level = cmp.levels["1 % R"]
    k = int(np.argmin([abs(math.log(e / level)) for e in front.errors]))
    return cmp.row(front.labels[k])


def main(out_dir="optform-out/demo", quick: bool = False, as_json: bool = False,
         executor=None) -> dict:
    out = prepare_out(out_dir)
    t0 = time.perf_counter()
    horizon = 30.0 if quick else 60.0
    log = (lambda msg: None) if as_json else (lambda msg: print(msg, file=sys.stderr))
    if not loops_cached():
        # a fresh installation: compile the rules' event loops on every core at once
        log("[demo] first run: compiling the event loops in parallel (once per installation) ...")
        precompile(_compile_set(), workers=os.cpu_count())
    verdicts: dict = {}
    cmps = {}
    for name in CLASSES:
        log(f"[demo] fronts, {name}: every rule over its grid, the common period over its "
            "periods and phases, verdicts from certify_trigger ...")
        cmps[name] = comparison(name, horizon, verdicts, executor)
    cmp = cmps[HEADLINE_CLASS]
    head = cmp.headline()
    point = design_point(cmp, head["rule"]) if head else None
    rule = point.communication() if point else optform.comm.HubPromise(epsilon=EPSILON)
    log(f"[demo] unicycles on the references of {point.label if point else rule} ...")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optform.errors.OptformWarning)
        res = optform.simulate(headline_scenario(horizon, communication=rule, vehicles=VEHICLES),
                               progress=False)
    trk = res.tracking
    tracking = {
        "controller": type(trk.controller).__name__,
        "references": point.label if point else rule_text(rule),
        "final_tracking_error_m": np.asarray(trk.final_error()).tolist(),
        "peak_tracking_error_after_20s_m": np.asarray(trk.peak_error(after=20.0)).tolist(),
        "time_saturated_s": np.asarray(trk.time_saturated).tolist(),
        "limits_respected": bool(trk.limits_respected),
    }
    fig = _overview(res, cmp, point, horizon)
    figf = _fronts_figure(cmps, horizon)
    figf.savefig(out / "demo_fronts.png", dpi=110, bbox_inches="tight")
    plt.close(figf)
    gif = None
    try:
        gif = str(trk.save_gif(out / "demo_fig16.gif", duration=6.0 if quick else 10.0))
    except Exception as exc:  # noqa: BLE001 - the GIF is a convenience, the PNG the record
        log(f"[demo] GIF not written: {exc}")
    text = headline_text(cmp, head)
    classes = {}
    for name, c in cmps.items():
        classes[name] = {
            "scenario": c.scenario, "headline": c.headline(),
            "savings": [s for s in c.savings() if s["against"] == "best schedule"],
            "fronts": c.fronts(),
            "comparison_file": str(c.save(out / f"demo_comparison_{_slug(name)}.json"))}
    numbers = write_outputs("demo", out, {
        "scenario": "[P] Fig 16: diamond N = 4 (R = 2 m) on a sawtooth path",
        "information_model": cmp.information_model, "criterion": cmp.criterion,
        "levels": cmp.levels, "grid": cmp.grid, "epsilon_m": EPSILON,
        "surface_time_assumed_s": SURFACE_TIME,
        "lower_bound_common_period": cmp.lower_bound,
        "headline": head, "headline_text": text,
        "fronts": cmp.fronts(), "savings": [s for s in cmp.savings()
                                             if s["against"] == "best schedule"],
        "classes": classes, "tracking": tracking, "gif": gif,
        "fronts_png": str(out / "demo_fronts.png"),
        "comparison_file": classes[HEADLINE_CLASS]["comparison_file"],
        "wall_time_s": time.perf_counter() - t0}, fig)
    if not as_json:
        print(savings_table(cmps))
        print()
        print(front_table(cmp, head))
        print()
        print(text)
        print(f"unicycles ({tracking['controller']}) on the references of "
              f"{tracking['references']}: final tracking error "
              f"{np.round(tracking['final_tracking_error_m'], 4).tolist()} m, saturated "
              f"{np.round(tracking['time_saturated_s'], 1).tolist()} s, limits respected: "
              f"{tracking['limits_respected']}")
        print(f"plots, GIF and numbers in {out} ({time.perf_counter() - t0:.1f} s)")
    return numbers


def rule_text(rule) -> str:
    from optform.analysis import rule_label

    return rule_label(rule)


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name.split(" (")[0]).strip("_")


# ------------------------------------------------------------------ text
def savings_table(cmps: dict) -> str:
    """Every class and rule family: the saving of its certified front against the best
    schedule front, with units and a legend."""
    first = next(iter(cmps.values()))
    levels = first.levels
    head = (f"{'class / rule family':<34}{'listens':>8}{'common e range (m)':>20}"
            f"{'median':>8}{'min-max':>12}{'below':>7}"
            + "".join(f"{'at ' + _level_name(k, v):>15}" for k, v in levels.items())
            + f"{'/oracle':>9}")
    lines = ["saving x = surfacings of the best schedule front / of the rule's CERTIFIED "
             "front at equal error (> 1: the rule needs fewer)",
             "information model (every class): "
             + first.information_model.get("text", "").split(" (turns at")[0],
             f"error e: {first.criterion.get('text', '')}", "", head, "-" * len(head)]
    for name, cmp in cmps.items():
        turns = cmp.scenario.get("breaks") or []
        lines.append(f"{name}: turns at {', '.join(f'{t:g}' for t in turns)} s" if turns
                     else f"{name}: stationary")
        for s in cmp.savings():
            if s["front"] != "certified" or s["against"] != "best schedule":
                continue
            rng = s["error_range"]
            below = f"{100 * s['below_fraction']:.0f} %" if rng else "-"
            lines.append(
                f"  {s['rule'][:32]:<32}{_yes(s['listening']):>8}"
                f"{(f'{rng[0]:.2g} - {rng[1]:.2g}' if rng else 'no overlap'):>20}"
                f"{_x(s['median']):>8}"
                f"{(_x(s['min']) + '-' + _x(s['max'])) if rng else '-':>12}"
                f"{below:>7}"
                + "".join(f"{_x(s['levels'].get(k)):>15}" for k in levels)
                + f"{_x(s['oracle_ratio']):>9}")
        for note in cmp.notes:
            lines.append(f"  (left out: {note})")
    r = first.scenario.get("radius")
    lines += ["", "legend: listens = the rule needs its neighbours to surface with it at "
              "every event; common e range = the errors both fronts reach (m); median, "
              "min-max = of x over that range (log e); below = the part of the range "
              "where the rule's front needs fewer surfacings; at <level> = x at that error "
              f"(R = {r:g} m, the formation's radius; - outside the common range); /oracle = "
              "surfacings of the rule / of the oracle at equal error (- without an oracle)"]
    return "\n".join(lines)


def front_table(cmp, head) -> str:
    """The points on the headline rule's certified front and on the best schedule front."""
    rows = []
    fams = ([head["rule"]] if head else []) + ["best schedule"]
    h = (f"{'front point':<44}{'surfacings':>11}{'broadcasts+listens':>20}{'error e (m)':>13}"
         f"{'mean |e| (m)':>14}{'longest dive (s)':>18}  verdict")
    rows += [f"fronts of {HEADLINE_CLASS}", h, "-" * len(h)]
    for fam in fams:
        fr = cmp.front(fam, certified=fam != "best schedule")
        rows.append(f"{fam}{' (CERTIFIED points)' if fam != 'best schedule' else ''}:")
        for lab in fr.labels:
            r = cmp.row(lab)
            rows.append(f"  {lab[:42]:<42}{r.surfacings:>11}{f'{r.broadcasts}+{r.listens}':>20}"
                        f"{r.error:>13.3g}{r.mean_error:>14.3g}{r.max_interval:>18.2f}  "
                        + (r.verdict if r.kind != "schedule" else f"{r.verdict} (schedule)"))
    rows.append("longest dive: the longest time a vehicle stayed submerged; a schedule's "
                "error e is the worst over its 8 phases, its surfacings the fewest")
    return "\n".join(rows)


def headline_text(cmp, head) -> str:
    """The demo's conclusion, with its numbers (says so if the 2x target is not met)."""
    if head is None:
        return ("no CERTIFIED rule without listening has a front that overlaps the best "
                "schedule front: see the table")
    s = cmp.saving(head["rule"])
    lo, hi = s["error_range"]
    at = ", ".join(f"{_x(v)} at {_level_name(k, cmp.levels[k])}"
                   for k, v in s["levels"].items())
    text = (f"{head['rule']} (no listening; every point of its front CERTIFIED by "
            f"certify_trigger) against the best schedule front: median saving "
            f"{head['saving_median']:.2f}x over the errors both reach ({lo:.2g} to {hi:.2g} m; "
            f"from {head['saving_range'][0]:.2f}x to {head['saving_range'][1]:.2f}x; the rule "
            f"needs fewer surfacings on {100 * s['below_fraction']:.0f} % of that range); {at}.")
    if s["oracle_ratio"] is not None:
        text += f" Price of not listening: {s['oracle_ratio']:.2f}x the oracle's surfacings."
    if head["saving_median"] >= 2.0:
        text += " The target (a median saving >= 2) is met."
    else:
        text += f" The target (a median saving >= 2) is not met: {head['saving_median']:.2f}x."
    return text


def _level_name(key, value) -> str:
    return f"{value * 100:g} cm" if value < 1 else f"{value:g} m"


def _x(v) -> str:
    return "-" if v is None else f"{v:.2f}"


def _yes(v) -> str:
    return "-" if v is None else ("yes" if v else "no")


# ------------------------------------------------------------------ plots
def _overview(res, cmp, point, horizon):
    """Trajectories (top, equal aspect, full width: the sawtooth is about 3 times wider
    than high), the formation error of the unicycles' references against the schedule
    that reaches the same error with the fewest surfacings, and the surfacings."""
    trk = res.tracking
    pos = np.concatenate([np.asarray(trk.states)[..., :2].reshape(-1, 2),
                          np.asarray(res.references).reshape(-1, 2)])
    pad = 1.0
    span = pos.max(axis=0) - pos.min(axis=0) + 2 * pad
    top = 13.0 * span[1] / span[0] + 0.9  # the trajectories' own aspect, full width
    fig = plt.figure(figsize=(14, top + 4.2), layout="constrained")
    gs = fig.add_gridspec(2, 2, height_ratios=(top, 4.2))
    ax0 = fig.add_subplot(gs[0, :])
    trk.plot(ax=ax0)
    ax0.set_xlim(pos[:, 0].min() - pad, pos[:, 0].max() + pad)
    ax0.set_ylim(pos[:, 1].min() - pad, pos[:, 1].max() + pad)
    ax0.set_aspect("equal", adjustable="box")
    ax0.set_xlabel("x (m)")
    ax0.set_ylabel("y (m)")
    ref = point.label if point else "the references"
    ax0.set_title(f"unicycles (solid, triangles) chasing the references of {ref} (dashed)")
    ax1 = fig.add_subplot(gs[1, 0])
    turns = PATH.turn_times(horizon)
    res.plot("error", ax=ax1, turn_times=turns, label=f"{ref}: {res.stats['surfacings']} "
             "surfacings", color="k")
    if point is not None:
        sched = cmp.front("best schedule")
        k = int(np.searchsorted(np.asarray(sched.errors), point.error, side="right")) - 1
        if k >= 0 and sched.labels[k] in cmp.results:
            r = cmp.row(sched.labels[k])
            cmp.results[r.label].plot(
                "error", ax=ax1, color="tab:orange", linestyle="--",
                label=f"{r.label} (worst phase): {r.surfacings} surfacings, error "
                      f"{r.error:.2g} m <= {point.error:.2g} m")
    ax1.axvline(cmp.scenario["horizon"] / 3, color="0.5", ls="--", lw=0.8,
                label="end of the transient: the error e is the peak after it")
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("formation error |x - x_f| (m, all vehicles)")
    ax1.legend(fontsize=7, loc="lower left")
    ax1.set_title("formation error of the references (turns dotted)")
    ax2 = fig.add_subplot(gs[1, 1])
    res.plot("timeline", ax=ax2)
    ax2.set_xlabel("time (s)")
    ax2.set_title(f"surfacings of {ref} (vehicles 1-4, colours as above)")
    return fig


def _fronts_figure(cmps: dict, horizon: float):
    """One panel of fronts per scenario class (the first the headline)."""
    fig, axes = plt.subplots(1, len(cmps), figsize=(6.2 * len(cmps), 5.4),
                             layout="constrained", squeeze=False)
    for k, (ax, (name, cmp)) in enumerate(zip(axes[0], cmps.items(), strict=True)):
        cmp.plot(ax=ax, legend=k == 0)
        h = cmp.headline()
        sub = (f"best certified rule without listening: {h['rule']}, median saving "
               f"{h['saving_median']:.2f}x" if h else "no certified rule without listening "
               "overlaps the schedules")
        ax.set_title(f"{name}, {horizon:g} s\n{sub}", fontsize=9)
    return fig
