"""Plots of Results (matplotlib, headless-safe: the Agg backend is used when no
display is available). Plots read a :class:`~optform.sim.Result`; they never re-run."""

from ._plots import plot_error, plot_lyapunov, plot_result, plot_timeline, plot_trajectories

__all__ = ["plot_result", "plot_trajectories", "plot_error", "plot_timeline", "plot_lyapunov"]
