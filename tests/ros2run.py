"""The lookup `ros2 run <pkg> <exe>` performs (ros2cli's ros2run + ros2pkg, Jazzy), for tests.

ros2cli is not installable here, so the tests use this faithful copy of its search: the package
prefix is the first AMENT_PREFIX_PATH entry whose ament index lists the package, and the
executable is the unique file named <exe> with the executable bit under <prefix>/lib/<pkg>
(dot-directories skipped).
"""
import os
from pathlib import Path


def package_prefix(package, env):
    """Return the install prefix of `package` from env['AMENT_PREFIX_PATH'] (or LookupError)."""
    for prefix in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        marker = Path(prefix) / 'share/ament_index/resource_index/packages' / package
        if prefix and marker.is_file():
            return Path(prefix)
    raise LookupError(f'package {package!r} not found in the ament index')


def find_executable(package, executable, env):
    """Return the path `ros2 run package executable` would start, or raise LookupError."""
    base = package_prefix(package, env) / 'lib' / package
    found = []
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = [d for d in dirnames if not d.startswith('.')]
        for name in filenames:
            path = Path(dirpath) / name
            if name == executable and os.access(path, os.X_OK):
                found.append(path)
    if len(found) != 1:
        raise LookupError(f'{len(found)} executables named {executable!r} under {base}')
    return found[0]
