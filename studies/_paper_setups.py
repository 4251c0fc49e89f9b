"""Scenario set-ups shared by several studies and the demo (one place for each)."""

from __future__ import annotations

import optform
from optform.comm import CommonPeriod, Continuous
from optform.graphs import figure3

#: [P] Fig 7 caption: x0 = [2, 4, 6, 8, 10], x_f = [1, 2, 3, 4, 5], gain 0.5
FIG7_X0 = [2.0, 4.0, 6.0, 8.0, 10.0]
FIG7_XF = [1.0, 2.0, 3.0, 4.0, 5.0]
FIG7_GAIN = 0.5
#: [P] Fig 1: control update every tau = 0.3 s
FIG1_PERIOD = 0.3


def fig7_scenario(communication=None, law: str = "transformed", horizon: float = 20.0,
                  name: str = "fig07") -> optform.Scenario:
    """The 5-agent set-up of [P] Figs 1 and 7 on the Fig 3 graph (the paper does not
    name the graph of Figs 1 and 7; we use its only 5-vehicle example), every
    vehicle pinned (a0 = 1, eq 17)."""
    return optform.Scenario(
        topology=figure3(), formation=FIG7_XF, initial=FIG7_X0, law=law, gain=FIG7_GAIN,
        pinning=1.0, communication=communication or Continuous(), horizon=horizon,
        samples=801, name=name)


def fig1_scenario(horizon: float = 20.0, law: str = "transformed") -> optform.Scenario:
    """[P] Fig 1: the Fig 7 set-up with a common surfacing period of 0.3 s."""
    return fig7_scenario(CommonPeriod(FIG1_PERIOD), law=law, horizon=horizon, name="fig01")
