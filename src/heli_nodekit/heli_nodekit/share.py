"""Where a package's installed data is: the checkout's when the package runs from it (an editable install),
otherwise ``share/<package>/`` -- through the ament index when a workspace is sourced, else under the package's
install prefix (a pip or colcon install puts ``share/`` beside ``lib/``)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["share_candidates"]


def share_candidates(package: str, module_file: str, checkout_dir: str, share_dir: str):
    """The directories to look in, in order, for ``module_file`` (a module of ``package``, at
    ``<checkout>/src/<package>/<package>/``): ``<checkout>/<checkout_dir>`` when the package runs from a
    checkout, then ``share/<package>/<share_dir>`` of the ament index and of the install prefix."""
    here = Path(module_file).resolve()
    checkout = here.parents[3]
    if (checkout / "src" / package / "package.xml").is_file():
        yield checkout / checkout_dir
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            yield Path(get_package_share_directory(package)) / share_dir
        except (PackageNotFoundError, LookupError, ValueError, OSError):  # not indexed, or no AMENT_PREFIX_PATH
            pass
    except ImportError:
        pass
    for parent in here.parents:  # <prefix>/lib/pythonX.Y/site-packages/<package>/<module>.py
        if parent.name in ("site-packages", "dist-packages"):
            yield parent.parents[2] / "share" / package / share_dir
            break
