"""Control: laws, profiles, strategies, the two-stage controller, estimators, monitors."""
