"""Studies (formerly the top-level eval/ drivers): evaluation episodes, the stress benchmark, the camera-failure
study, result tables and comparisons, rendering. Results go to the checkout's eval/results/ by default."""
