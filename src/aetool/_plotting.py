"""One way to create figures, so that every ``.plot()`` shows exactly once in a notebook.

In a Jupyter kernel with the inline backend, a figure can reach the page two ways: a
pyplot-managed figure is sent by matplotlib-inline's ``post_execute`` flush at the end of the
cell, and a :class:`~matplotlib.figure.Figure` that is the cell's last expression is sent by
IPython's display formatter. A pyplot figure returned as the last line therefore shows twice,
and a bare ``Figure()`` not on the last line shows not at all.

So figures are made *outside* pyplot (nothing to flush, nothing kept alive in pyplot's
registry, no "more than 20 figures" warning in scripts) and, inside a kernel, remembered until
the cell ends; a ``post_execute`` hook then displays those that were not already displayed as
the cell's result. Outside IPython (scripts, Agg) a plain Figure is returned for ``savefig``.
Where pyplot has been imported with a backend that opens windows or widgets (a desktop script
ending in ``plt.show()``, ``%matplotlib qt`` or ``widget``), the figure is made by pyplot so
that it appears there, as users of those backends expect.
"""

from __future__ import annotations

import sys
from typing import Any, Literal

# figures made during the running cell; held strongly (a figure whose result the cell threw
# away is a reference cycle the garbage collector may free before the cell ends) and let go
# at the end of the cell
_PENDING: list[Any] = []
_HOOKED: set[int] = set()


def _kernel_shell() -> Any:
    """The running IPython shell if it displays rich output (a Jupyter kernel), else None."""
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return None
    try:
        shell = ipython.get_ipython()
    except Exception:  # a broken IPython must not break plotting
        return None
    if shell is None or not hasattr(shell, "kernel"):
        return None
    return shell


_FILE_BACKENDS = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


def _backend() -> str:
    import matplotlib

    # None while matplotlib has not yet chosen one; asking would make it import a GUI toolkit
    # (a private RcParams method, present since matplotlib 3.5 but missing from its type stubs)
    name = matplotlib.rcParams._get_backend_or_none()  # type: ignore[attr-defined]
    return str(name or "").lower()


def _inline_backend() -> bool:
    return "inline" in _backend()


def _window_backend() -> bool:
    """A backend that opens windows (or widgets), used by someone who imported pyplot."""
    if "matplotlib.pyplot" not in sys.modules:
        return False
    b = _backend()
    return bool(b) and b not in _FILE_BACKENDS and "inline" not in b


def _show_pending() -> None:
    """``post_execute``: display this cell's figures that the cell's result did not show."""
    shell = _kernel_shell()
    figures = list(_PENDING)
    _PENDING.clear()
    if shell is None or not figures:
        return
    from IPython.display import display

    last = getattr(shell, "last_execution_result", None)
    shown = getattr(last, "result", None)
    for fig in figures:
        if fig is shown or not fig.axes:
            continue
        display(fig)


def _register(fig: Any, shell: Any) -> None:
    if id(shell) not in _HOOKED:
        # the Figure formatter exists only once the inline backend module has been imported;
        # importing it here lets a Figure as the cell's last line render as an image even in a
        # notebook that never imported pyplot itself
        import matplotlib_inline.backend_inline  # noqa: F401

        shell.events.register("post_execute", _show_pending)
        _HOOKED.add(id(shell))
    _PENDING.append(fig)


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    *,
    figsize: tuple[float, float] = (9.0, 4.0),
    layout: Literal["constrained", "compressed", "tight"] | None = "constrained",
    **subplot_kw: Any,
) -> tuple[Any, Any]:
    """A new Figure and its axes (as :func:`matplotlib.pyplot.subplots` returns them).

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    figsize : (float, float)
        Size in inches.
    layout : {"constrained", "compressed", "tight"} or None
        Matplotlib layout engine ("constrained" keeps labels clear of each other).
    **subplot_kw
        Passed to :meth:`Figure.subplots` (``sharex``, ``squeeze``, ``gridspec_kw`` ...).
    """
    shell = _kernel_shell()
    inline = shell is not None and _inline_backend()
    if not inline and _window_backend():
        # a window backend: pyplot owns the figure, so plt.show() (or ipympl) shows it
        import matplotlib.pyplot as plt

        return plt.subplots(nrows, ncols, figsize=figsize, layout=layout, **subplot_kw)
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    axes = fig.subplots(nrows, ncols, **subplot_kw)
    if inline:
        _register(fig, shell)
    return fig, axes


def figure_for(ax: Any = None, **kwargs: Any) -> tuple[Any, Any]:
    """``(figure, ax)``: the caller's axes and their figure, or a new single-axes figure.

    A figure drawn into the caller's own axes is the caller's to show; only new figures are
    displayed at the end of the cell.
    """
    if ax is not None:
        return ax.figure, ax
    return new_figure(1, 1, **kwargs)


def register_figure(fig: Any) -> Any:
    """Have a figure made elsewhere (e.g. by ``Figure()``) shown once at the end of the cell."""
    shell = _kernel_shell()
    if shell is not None and _inline_backend():
        _register(fig, shell)
    return fig


# ---------------------------------------------------------------------- amplitudes for display

_TO_VOLT = {"V": 1.0, "mV": 1e-3, "uV": 1e-6, "µV": 1e-6}


def db_ae(amplitude: float, unit: str, gain_dB: float) -> float | None:
    """Amplitude in dB_AE: dB re 1 µV at the sensor, ``20 log10(V_sensor / 1 µV)``.

    ``V_sensor = V / 10^(gain_dB / 20)``: the recorded voltage referred back through the
    preamplifier, as Vallen systems (and ``vallenae.features.amplitude_to_db``) report it.
    None when the unit is not a voltage or the amplitude is not positive.
    """
    k = _TO_VOLT.get(unit)
    if k is None or amplitude is None or not amplitude > 0:
        return None
    import math

    return 20.0 * math.log10(amplitude * k / 10.0 ** (gain_dB / 20.0) / 1e-6)


def amplitude_text(amplitude: float | None, unit: str, gain_dB: float | None = None) -> str:
    """``"3.2 mV (70.1 dB_AE)"``-style text for an event amplitude."""
    if amplitude is None:
        return "–"
    text = f"{amplitude:.4g} {unit}".strip()
    if gain_dB is not None:
        d = db_ae(amplitude, unit, gain_dB)
        if d is not None:
            text += f" ({d:.1f} dB_AE)"
    return text
