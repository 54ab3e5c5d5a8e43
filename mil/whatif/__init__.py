"""What-if forks: the bench state captured at any instant of a run, branches played from it with
the controller switched off and a fixed command law, and the criticality measures built on them
(the `brake` reference every run is judged against, time-to-brake and time-to-steer)."""
