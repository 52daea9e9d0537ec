"""The run machinery: the stage log, the work plan and its executors, recorded and evidence bundles,
machine records. It runs and records the stages (:mod:`vexcite.experiment.stages`); no stage
imports it. See :mod:`vexcite.experiment` for the list.
"""
