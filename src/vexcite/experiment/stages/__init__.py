"""The chapters' stages: what each chapter computes, cached in the artifact store.

One module (or, for chapter 10, a few) per chapter or group of chapters; see
:mod:`vexcite.experiment` for the list. Stages import the settings floor (profiles, store,
controllers, weather files) and the library below it, never the run machinery above them.
"""
