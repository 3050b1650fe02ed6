"""qm's Python tools, one package (see python/README.md):

    qmtools.paths        where the source tree and the build are; use_build_dir() makes the
                         generated LCM types (<build>/python, package `qm`) importable
    qmtools.lcmlog       reading LCM logs (lcm.EventLog, with qm's truncation/corruption reports)
    qmtools.qmlog        the `./qm log` CLI
    qmtools.toml_write   writing TOML (launch files, config overlays, disturbances)
    qmtools.stack        launch files, running the supervisor, reading what it recorded, waiting
    qmtools.experiments  scenario runner, metrics, plots, renders, sweep, `./qm experiment` / demo
    qmtools.candecode    the SocketCAN / candump decoder
    qmtools.bench        `./qm bench`
"""
