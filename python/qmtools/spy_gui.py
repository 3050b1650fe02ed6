"""`qm spy --gui`: the stock Java lcm-spy with qm's message types on its classpath.

Debian 12's /usr/bin/lcm-spy passes -Xincgc, which JDK 17 refuses ("Unrecognized VM option"), so
this starts lcm-spy's main class (lcm.spy.Spy) directly. The classpath: Debian's lcm.jar and
jchart2d.jar (liblcm-java, libjchart2d-java) and <build>/lcmtypes/java/qm_lcmtypes.jar (the
CMake target qm_lcmtypes_java: lcm-gen --java, javac, jar), in which lcm-spy finds qm's types by
their fingerprints and decodes every qm channel.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

SYSTEM_JARS = ("/usr/share/java/lcm.jar", "/usr/share/java/jchart2d.jar")
MAIN_CLASS = "lcm.spy.Spy"


class GuiError(Exception):
    pass


def types_jar(build):
    return Path(build) / "lcmtypes" / "java" / "qm_lcmtypes.jar"


def classpath(build):
    jars = list(SYSTEM_JARS) + [str(types_jar(build))]
    missing = [j for j in jars if not os.path.isfile(j)]
    if missing:
        hint = ("build the target qm_lcmtypes_java (cmake --build %s --target qm_lcmtypes_java)" % build
                if str(types_jar(build)) in missing else "install liblcm-java and libjchart2d-java (./qm setup)")
        raise GuiError("missing %s: %s" % (", ".join(missing), hint))
    return ":".join(jars)


def command(build, url, main_class=MAIN_CLASS, extra_classpath=()):
    """The java command line of lcm-spy on `url` (a list for subprocess)."""
    java = shutil.which("java")
    if java is None:
        raise GuiError("no java on PATH: install a JRE (default-jre-headless; ./qm setup)")
    cp = classpath(build)
    if extra_classpath:
        cp = ":".join([cp, *extra_classpath])
    # The wrapper's options minus -Xincgc: IPv4 multicast, a bounded heap, assertions.
    return [java, "-Djava.net.preferIPv4Stack=true", "-Xmx256m", "-Xms64m", "-ea", "-cp", cp, main_class,
            "--lcm-url=" + url]


def launch(build, url):
    """Runs lcm-spy in the foreground on `url`; returns its exit code."""
    try:
        if not os.environ.get("DISPLAY"):
            raise GuiError("no display ($DISPLAY is not set): lcm-spy is graphical; `qm spy` is the terminal view")
        cmd = command(build, url)
    except GuiError as e:
        print("qm spy --gui: error: %s" % e, file=sys.stderr)
        return 2
    print("qm spy --gui: lcm-spy on %s" % url, file=sys.stderr)
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt:
        return 130
