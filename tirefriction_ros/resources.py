"""Find the package's shared files (msg_defs/, config/) in a source tree, venv or ROS install."""

from __future__ import annotations

import sys
from pathlib import Path

from tirefriction_ros.core.errors import ConfigError

PACKAGE = 'tirefriction_ros'
#: The embedded paper campaign, below ``config/``.
DEFAULT_CAMPAIGN = 'campaign_paper.yaml'


def _ament_share() -> Path | None:
    """Return the package's ament share directory, or None outside a ROS environment."""
    try:
        # present in a ROS environment, absent in a plain venv
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(PACKAGE))
    except (LookupError, ValueError, OSError):
        # PackageNotFoundError is a KeyError; an unset AMENT_PREFIX_PATH is an OSError
        return None


def share_candidates(relative: str) -> list[Path]:
    """Where ``relative`` may live, in order of preference.

    The source tree (an editable install), ``<sys.prefix>/share/tirefriction_ros``
    (a pip install) and the ament share directory (a colcon install).
    """
    places = [
        Path(__file__).resolve().parents[1] / relative,
        Path(sys.prefix) / 'share' / PACKAGE / relative,
    ]
    share = _ament_share()
    if share is not None:
        places.append(share / relative)
    return places


def find_share(relative: str) -> Path | None:
    """The first existing candidate for ``relative``, or None."""
    return next((p for p in share_candidates(relative) if p.exists()), None)


def shipped_file(relative: str, what: str) -> Path:
    """The shipped file ``relative`` (``config/...``), from the source tree or the share directory.

    Raises
    ------
    ConfigError
        If it is installed in none of the places of `share_candidates`; the
        message names it as ``what``.
    """
    found = find_share(relative)
    if found is None:
        looked = [str(p) for p in share_candidates(relative)]
        msg = f'{what} is not installed; looked in {looked!r}'
        raise ConfigError(msg)
    return found


def default_campaign_path() -> Path:
    """The embedded paper campaign, from the source tree or the installed share directory.

    Raises
    ------
    ConfigError
        If the campaign is installed in none of the places of `share_candidates`.
    """
    return shipped_file(f'config/{DEFAULT_CAMPAIGN}', 'the default campaign')


def campaign_path(name: str) -> Path:
    """The shipped campaign ``config/campaign_<name>.yaml`` (``paper``, ``suv``, ``compact``...).

    Raises
    ------
    ConfigError
        If it is installed in none of the places of `share_candidates`.
    """
    return shipped_file(f'config/campaign_{name}.yaml', f'the campaign {name!r}')
