# %% [markdown]
# # Sextant from Python: render, detect, solve, plot
# Run as a script (`python python/examples/render_detect_solve.py OUT.png`) or cell by cell.

# %%
import sys

import numpy as np

import sextant

image, truth = sextant.render(83.8, -1.2, 0.0, seed=1)  # Orion's belt, the default camera
print(f"frame {image.shape}, {len(truth['catalog_id'])} stars on it")

# %%
# The camera it was rendered with (truth["model_toml"]); with no model_toml, detect estimates
# the camera from the frame, as for a photograph (see solve_real_image.py).
stars = sextant.detect(image, algorithm="gauss_fit", model_toml=truth["model_toml"])
clean = stars["flags"] == 0
print(f"{len(stars['flags'])} detections, {clean.sum()} clean")

# %%
solution = sextant.solve(stars)
print("solved:", solution["valid"], "RA/Dec/roll", np.round(solution["ra_dec_roll_deg"], 5))
sigma_arcsec = np.degrees(np.sqrt(np.diag(solution["covariance_rad2"]))) * 3600
print("1-sigma x / y / roll, arcsec:", np.round(sigma_arcsec, 2))

# %%
out = sys.argv[1] if len(sys.argv) > 1 else "render_detect_solve.png"
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no plot")
else:
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.imshow(np.clip(image, 50, 200), cmap="gray", origin="upper")
    ax.scatter(truth["x_px"], truth["y_px"], s=60, facecolors="none", edgecolors="tab:blue", label="truth")
    ax.scatter(stars["x_px"][clean], stars["y_px"][clean], s=12, c="tab:red", label="detected")
    ax.set_title(f"{clean.sum()} stars, solved to RA {solution['ra_dec_roll_deg'][0]:.4f}°")
    ax.legend()
    fig.savefig(out, dpi=100)
    print("plot:", out)
