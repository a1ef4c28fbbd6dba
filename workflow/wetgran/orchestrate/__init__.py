"""The measurement pipeline: runs on a pool, stored runs to a measurement, sweeps.

:mod:`~wetgran.orchestrate.executor`
    One ladder run as the unit of work (:func:`~wetgran.orchestrate.executor.execute_run`)
    and the pool that runs and stores them.
:mod:`~wetgran.orchestrate.aggregate`
    The stored runs of a state point -> its
    :class:`~wetgran.results.schema.Measurement`.
:mod:`~wetgran.orchestrate.measure`
    :func:`~wetgran.orchestrate.measure.measure`,
    :func:`~wetgran.orchestrate.measure.sweep`,
    :func:`~wetgran.orchestrate.measure.run_all`,
    :func:`~wetgran.orchestrate.measure.extend_runs`.
"""
