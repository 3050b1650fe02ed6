"""The paper's experiments as one command (`./qm experiment <name>`, `./qm demo`, `./qm sweep`):
runner (a scenario x a mode under the supervisor, configs as overlays), metrics (from a run's log
alone), plots, render (qm_render pictures), sweep, experiment (the CLI), demo, and
arm_proxy_analysis (the linear analysis behind the arm's proxy gains)."""
