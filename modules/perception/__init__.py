"""Perception of the modules: trackers (Kalman filters), gaze schedulers (Eq. 11) and the
measurement sources behind one ``Perception`` protocol."""
