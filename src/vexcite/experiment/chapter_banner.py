"""The line at the top of every chapter (the profile, its weather and its reductions), and the words
for a count in the chapters' sentences."""

from __future__ import annotations

from vexcite.experiment.profiles import Profile, get_profile

__all__ = ["banner", "ordinal"]


def banner(profile: str | Profile) -> str:
    """The top of every chapter: one short Markdown line naming the profile and its weather, with
    the profile's reductions against the paper's protocol behind a toggle (an HTML ``<details>``)."""
    import html

    p = get_profile(profile)
    weather = (f"typical-year weather files from `{p.weather_dir}`" if p.weather_dir else "generated weather")
    line = f"**Profile `{p.name}`** · {weather}"
    if not p.reductions:
        return line + " · the paper's protocol, no reductions"
    items = "".join(f"<li>{html.escape(r)}</li>" for r in p.reductions)
    return (f"{line} · {len(p.reductions)} reductions against the paper's protocol\n\n"
            f"<details><summary>the reductions of profile {p.name}</summary><ul>{items}</ul></details>")


def ordinal(n: int) -> str:
    """``n`` as an English ordinal: ``"2nd"``, ``"3rd"``, ``"4th"``, ``"11th"``, ``"21st"`` (as in "every
    2nd target")."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"ordinal takes an integer >= 1, got {n!r}")
    suffix = "th" if 11 <= n % 100 <= 13 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"
