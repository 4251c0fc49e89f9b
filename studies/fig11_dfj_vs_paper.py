"""[P] Fig 11: the rule of [1] (DFJ, neighbours surface with the triggering vehicle)
next to the paper's rule (eq 43, only the triggering vehicle surfaces), N = 4.

[P] shows consensus trajectories with asterisks at the updates and says: "there
are more individual triggering instances in the new application. However ...
there are less total control updates in the new control".

Set-up (not stated in [P]; ours): consensus on a path of 4, K = 1, x0 = [0, 1, 3, 6],
sigma = 0.5, T = 12 s. DFJ (:class:`optform.comm.DFJ`: common a = 1/(2 n_max), no clamp;
its listeners surface too and are counted) is Zeno on this start as printed: vehicle 2's
intervals shrink geometrically (ratio about 0.44) to an accumulation point t* = 0.33952 s
(confirmed by an exact decimal event loop), where optform stops (JSON ``dfj_as_printed``:
88 surfacings; optform < 0.3 stepped past t* and reported 720 over 12 s, a float64
artefact). The panel and the count therefore use DFJ with a dead band of 0.001 (its
practical form: no Zeno, a minimum interval, the same convergence); the paper's rule with
its default clamp ``Clamp("auto", "auto")`` (tau_max_i = 0.99/(K n_i), tau_min_i = 0.01
tau_max_i).
The paper's rule needs tau_min: without it it deadlocks at the first old
neighbour record (reported in the JSON). We count every surfacing (a surfacing
is a control update).

The conclusion depends on a default, and the study measures how (JSON
``tau_min_sensitivity``): almost every interval of the paper's rule is its tau_min
clamp (f(0) > 0 from the gamma term), so its count is set by tau_min, not by the
trigger condition. Measured: DFJ with the dead band 477 surfacings (186 broadcasts, 291
listens, V_end / V0 = 1.8e-7); the paper's rule 23,786 at tau_min = 0.001 tau_max, 8053
at 0.003, 2524 at the default 0.01 (2384 of them tau_min clamps), 956 at 0.03, 420 at
0.1 and 235 at 0.3 tau_max. So "fewer total updates" fails at the default (2524 against
477) and holds from tau_min = 0.1 tau_max on (420, 235), while the convergence hardly
changes (V_end / V0 = 1.5e-7 to 1.8e-7 in every case): whichever way the comparison goes,
tau_min decides it, and a rule held by tau_min has no V-decrease claim while it is held
(corrections C13, C14). optform's comparison at equal error, rule against tuned
schedules, is ``optform demo`` and ``optform study comm_savings``.
"""

from __future__ import annotations

import numpy as np

import optform
from optform.comm import DFJ, Clamp, PaperRule
from optform.graphs import named
from optform.sim import lyapunov_audit

from ._common import plt, write_outputs

X0 = [0.0, 1.0, 3.0, 6.0]
#: DFJ's dead band in the comparison (as printed DFJ is Zeno on X0: see the docstring)
DFJ_DEAD_BAND = 1e-3


def _run(model, horizon, topo):
    sc = optform.Scenario(topology=topo, formation=np.zeros(4), pinning=0.0, initial=X0,
                          horizon=horizon, samples=801, communication=model)
    res = optform.simulate(sc, progress=False)
    return sc, res


#: tau_min of the paper's rule as a fraction of its tau_max (the default is TAU_MIN_FRACTION)
TAU_MIN_FRACTIONS = (0.001, 0.003, 0.01, 0.03, 0.1, 0.3)


def tau_min_sensitivity(horizon, topo, quick=False) -> list[dict]:
    """The paper's rule with ``tau_min = f tau_max_i``: surfacings, how many intervals the
    clamp set, V increases (exact audit), convergence."""
    from optform.comm import TAU_MAX_FACTOR

    degree = np.asarray(topo.laplacian().diagonal(), dtype=float)
    rows = []
    for frac in (0.001, 0.01, 0.3) if quick else TAU_MIN_FRACTIONS:
        lo = tuple(float(x) for x in frac * TAU_MAX_FACTOR / degree)
        sc, res = _run(PaperRule(sigma=0.5, clamp=Clamp(lo, "auto")), horizon, topo)
        audit = lyapunov_audit(sc, res)
        rows.append({"tau_min_over_tau_max": frac, "surfacings": res.stats["surfacings"],
                     "clamp_min": res.stats["clamp_min_count"],
                     "V_increase_intervals": audit["increases"],
                     "V_end_over_V0": audit["V_end"] / audit["V0"],
                     "deadlock": res.stats["deadlock"]})
    return rows


def main(out_dir="optform-out/studies", quick=False) -> dict:
    horizon = 3.0 if quick else 12.0
    topo = named("path", 4)
    cases = {"dfj [1]": DFJ(sigma=0.5, epsilon=DFJ_DEAD_BAND), "paper eq 43": PaperRule(sigma=0.5)}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True, layout="constrained")
    numbers = {"topology": topo.name, "x0": X0, "horizon": horizon, "runs": {}}
    for ax, (name, model) in zip(axes, cases.items(), strict=True):
        sc, res = _run(model, horizon, topo)
        audit = lyapunov_audit(sc, res)
        for i in range(4):
            line, = ax.plot(res.t, res.positions[:, i, 0], lw=1.2, label=f"vehicle {i + 1}")
            ev = res.events
            sel = (ev.vehicle == i) & (ev.time > 0)
            ax.plot(ev.time[sel], ev.position[sel, 0], "*", color=line.get_color(), ms=5)
        counts = res.surfacings_per_vehicle()
        ax.set_title(f"{name}: {int(counts.sum())} surfacings")
        ax.set_xlabel("t [s]")
        numbers["runs"][name] = {
            "surfacings": int(counts.sum()), "per_vehicle": counts.tolist(),
            "trigger_events": int(np.unique(res.events.time[res.events.time > 0]).size),
            "V_increase_intervals": audit["increases"], "clamp_min": res.stats["clamp_min_count"],
            "clamp_max": res.stats["clamp_max_count"], "deadlock": res.stats["deadlock"],
            "V_end_over_V0": audit["V_end"] / audit["V0"]}
    axes[0].set_ylabel("position x [m]")
    axes[0].plot([], [], "*", color="0.4", ms=5, label="surfacing")
    axes[0].legend(fontsize=8, loc="upper right")
    _, res1 = _run(DFJ(sigma=0.5), horizon, topo)  # as printed: Zeno at t* = 0.33952 s
    numbers["dfj_as_printed"] = {"accumulation": res1.stats["accumulation"],
                                 "surfacings": int(res1.stats["surfacings"]),
                                 "horizon_reached": res1.stats["horizon_reached"]}
    numbers["dfj_dead_band"] = DFJ_DEAD_BAND
    _, res0 = _run(PaperRule(sigma=0.5, clamp=Clamp(0.0, "auto")), horizon, topo)
    numbers["paper_without_tau_min"] = {"deadlock": res0.stats["deadlock"]}
    numbers["tau_min_sensitivity"] = tau_min_sensitivity(horizon, topo, quick)
    r = numbers["runs"]
    numbers["paper_fewer_total_updates"] = r["paper eq 43"]["surfacings"] < r["dfj [1]"]["surfacings"]
    numbers["paper_more_trigger_instants"] = (r["paper eq 43"]["trigger_events"]
                                              > r["dfj [1]"]["trigger_events"])
    fig.suptitle("[P] Fig 11: consensus N=4 (path); asterisks = surfacings")
    return write_outputs("fig11_dfj_vs_paper", out_dir, numbers, fig)


if __name__ == "__main__":
    import json

    out = main()
    print(json.dumps({k: out[k] for k in ("runs", "paper_fewer_total_updates")}, indent=2))
