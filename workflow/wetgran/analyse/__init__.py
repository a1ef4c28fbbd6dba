"""The analysis stage: the samples of one ladder run reduced to per-rate averages.

:mod:`~wetgran.analyse.timeseries`
    Statistics of stationary time series: transient detection, block averages,
    autocorrelation times.
:mod:`~wetgran.analyse.balance`
    The energy balance of a rate: shear work against rupture dissipation.
:mod:`~wetgran.analyse.ladder`
    The loop over the rates of a run (:class:`~wetgran.analyse.ladder.LadderAnalysis`)
    and the rung-stopping rule of an adaptive ladder.
:mod:`~wetgran.analyse.trajectory`
    Velocity profiles and coordination from the trajectory dumps (MDAnalysis).
"""
