"""The line at the top of every chapter: the profile, its weather and its reductions."""

from __future__ import annotations

from vexcite.experiment.profiles import Profile, get_profile

__all__ = ["banner"]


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
