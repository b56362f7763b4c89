"""The memory this machine has free: what the frame buffers, the diffraction PSFs and their FFT
grids are checked against before they are made (each refusal is one line with the figure)."""

from __future__ import annotations

from lenssim.base.errors import ConfigError


def available_memory_bytes() -> int | None:
    """``MemAvailable`` of /proc/meminfo (bytes), or None where that cannot be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


#: The share of the available memory one buffer (and what comes with it) may take.
MEMORY_SHARE = 0.8


def check_fits(need_bytes: float, source, key: str, what: str, remedy: str) -> None:
    """Refuse (ConfigError: ``source``, ``key``, one line) when ``need_bytes`` would take more than
    :data:`MEMORY_SHARE` of the memory available: "<what> needs about N GiB but only M GiB is
    available: <remedy>". Nothing is checked where the available memory cannot be read."""

    avail = available_memory_bytes()
    if avail is not None and need_bytes > MEMORY_SHARE * avail:
        raise ConfigError(
            source,
            key,
            f"{what} needs about {need_bytes / 2**30:.3g} GiB but only {avail / 2**30:.1f} GiB is available: {remedy}",
        )
