"""The simulation stage: one shear-rate ladder through LAMMPS, under its run guards.

:mod:`~wetgran.simulate.series`
    The data a run produces (:class:`~wetgran.simulate.series.RateSeries`,
    :class:`~wetgran.simulate.series.LadderRun`, :class:`~wetgran.simulate.series.Violation`).
:mod:`~wetgran.simulate.packing`
    The initial packing of a state point (:func:`~wetgran.simulate.packing.build_packing`).
:mod:`~wetgran.simulate.jamming`
    The jamming fraction of the mixture, measured by the same compression
    (:func:`~wetgran.simulate.jamming.measure_jamming`).
:mod:`~wetgran.simulate.guard`
    The run guards: their bounds in the deck and their verdict.
:mod:`~wetgran.simulate.run`
    :func:`~wetgran.simulate.run.run_ladder`: the packing, the deck, every rung.
:mod:`~wetgran.simulate.worker`
    :func:`~wetgran.simulate.worker.run_on_ranks`: the same ladder on many MPI ranks,
    in a worker under ``mpiexec``.
"""
