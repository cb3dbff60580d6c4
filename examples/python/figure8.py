# %% [markdown]
# # The paper's figure 8 from Python
#
# The six quadrotors of the paper, two of them steered by operators, keep their weighted
# rigidity eigenvalue λ7 above λmin while each estimates λ7 from range measurements and
# its neighbours' broadcasts. Figure 8 shows the true λ7 with every agent's estimate, and
# the estimate's error. Run it as a script (`python examples/python/figure8.py [OUT.png]`)
# or cell by cell in Jupyter or VS Code; it needs `pip install ./python matplotlib`.

# %%
import pathlib
import sys

import matplotlib

if __name__ == "__main__" and "ipykernel" not in sys.modules:
    matplotlib.use("Agg")  # a script writes the PNG; a notebook shows it
import matplotlib.pyplot as plt
import numpy as np

import rigidswarm

ROOT = pathlib.Path(__file__).resolve().parents[2] if "__file__" in globals() else pathlib.Path.cwd()

# %% The scenario, checked as `swarm check` checks it
scenario = rigidswarm.Scenario.load(ROOT / "configs" / "paper-six-quadrotors.toml")
start = scenario.check()
print(f"{scenario.name}: {scenario.n} robots, start λ7 = {start['lambda7']:.3f}")

# %% Run it in this process (the same numbers as `swarm sim`, about a second)
run = rigidswarm.simulate(scenario)
lambda_min = run.summary["lambda_min"]
warmup = scenario.get("controller.warmup")
print(f"λ7 min {run.summary['lambda7_min']:.3f} against λmin {lambda_min}; "
      f"e_λ rel mean {100 * run.summary['e_lambda_rel_mean']:.2f} %")

# %% Figure 8: the true λ7 and each agent's estimate; the estimate's error
fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
for i in range(run.n):
    top.plot(run.t, run.lambda7_hat[:, i], lw=0.9, label=f"estimate, agent {i}")
top.plot(run.t, run.lambda7, color="tab:blue", lw=2.5, label="λ7 (true)")
top.axhline(lambda_min, color="tab:red", ls="--", label=f"λmin = {lambda_min}")
top.set_ylim(0.0, 1.15 * max(run.lambda7.max(), lambda_min))
top.set_ylabel("λ7")
top.set_title("true λ7 (thick) and each agent's estimate")
top.legend(ncol=3, fontsize=7, loc="lower right")
after = run.t >= warmup
bottom.plot(run.t[after], run.e_lambda[after], color="tab:purple")
bottom.set_xlabel("time [s]")
bottom.set_ylabel("e_λ")
bottom.set_title(f"estimation error e_λ after the {warmup} s warm-up")
fig.tight_layout()

# %% Save (a script) or show (a notebook)
if __name__ == "__main__" and "ipykernel" not in sys.modules:
    out = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path("figure8.png")
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")
