import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import write_notebook

cells = [
("md", r"""
# Reproducibility: profiles and their reductions

Every number in this book comes from running the notebooks with one *profile*, a frozen set of
settings (`vexcite.experiment.Profile`). `paper` follows the paper's protocol everywhere; `quick`
(the default book on 2 CPU cores: about 50 minutes for the paper's chapters and 19 more for
chapter 10) and `smoke` (CI, minutes) reduce it. This page lists
every reduction of every profile, and the full settings of the profile that built this copy of the
book.
"""),
("code", r"""
import json

import pandas as pd
from IPython.display import Markdown, display

from vexcite import experiment as ex
"""),
("params", 'profile = "quick"'),
("hide", r"""
P = ex.get_profile(profile)
rows = []
for name, p in ex.PROFILES.items():
    for r in (p.reductions or ("none: the paper's protocol",)):
        rows.append({"profile": name, "reduction against the paper's protocol": r})
red = pd.DataFrame(rows)
ex.save_table(red, "reproducibility_reductions", P)
display(Markdown(f"This copy of the book was built with profile **`{P.name}`**."))
red.style.hide(axis="index")
"""),
("md", r"""
## Rerunning

```bash
make book                                   # the quick profile
.venv/bin/vexcite book --profile paper      # the full protocol (a GPU helps; runs unchanged on CUDA)
.venv/bin/papermill notebooks/05_zero_shot_mpc.ipynb out.ipynb -p profile smoke -k python3
```

Artifacts (tables as CSV, figures as PNG, datasets, models, closed-loop logs) are written to
`data/artifacts/<profile>/`, each keyed by a hash of the settings it depends on: change a setting and
exactly the stages that depend on it rerun; rerun unchanged and everything is loaded.

## Choices the paper leaves open

- **Weather.** The paper uses the cities' typical-year weather files. This book generates weather
  years from the cities' monthly climate figures (chapter 1 shows how close they are); any EPW or
  Modelica `.mos` file can replace the generator (`vexcite.weather.read_epw`, `read_mos`). Source
  winters A and B and the targets' year are different generated years.
- **Weather within a 15-min step**: interval means held over the step (and the controllers' 90 s
  sub-steps). **Solar position**: pvlib's NREL SPA (the reference's formulas are available as
  `solar_model="reference"`, < 0.02 K RMS apart).
- **Transformer**: the unknown future temperature enters the horizon tokens as 0 with an is-future
  flag; feed-forward width 2 x 192; pre-norm encoder blocks.
- **MAE test sets**: evaluated at the steps whose whole 12-h future lies inside the period.
- **Seeds**: MLPs are trained with several seeds and all of them share one MPC batch; tables give the
  mean over seeds and the spread.
"""),
("md", "## The full settings of this profile"),
("hide", r"""
print(json.dumps(P.to_dict(), indent=1, default=str))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "99_reproducibility.ipynb", cells)
