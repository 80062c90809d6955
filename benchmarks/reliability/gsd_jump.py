"""Run: python benchmarks/reliability/gsd_jump.py SOURCE_TREE (a git worktree of the commit to test).

Mean displacement beyond the affine shear between consecutive frames of the demo (N = 500,
frames every 0.25 strain), from the GSD alone: (unwrapped(k+1) - unwrapped(k)) - dgamma y_lab(k)."""
import sys, numpy as np, gsd.hoomd, subprocess, tempfile, os
tree = sys.argv[1]
d = tempfile.mkdtemp()
env = dict(os.environ, PYTHONPATH=tree + "/src")
subprocess.run([sys.executable, "-c", "import sys; from activesusp.cli import main; sys.exit(main())", "demo", "-o", d + "/r",
                "--set", "run.strain=1.5", "--set", "output.trajectory_every=0.25", "--quiet"], check=True, env=env)
fr = list(gsd.hoomd.open(d + "/r/trajectory.gsd"))
new = "simulation/velocity_gradient" in fr[0].log
U = []
for f in fr:
    lx, ly, _, xy = (float(v) for v in f.configuration.box[:4])
    img = f.particles.image[:, :2].astype(float)
    u = f.particles.position[:, :2].astype(float) + img[:, :1] * [lx, 0] + img[:, 1:] * [xy * ly, ly]
    U.append((u, float(f.log["simulation/strain"][0]), ly))
rows = []
for (u0, g0, ly), (u1, g1, _) in zip(U, U[1:]):
    ylab = u0[:, 1] + (0.0 if new else 0.5 * ly)
    na = u1 - u0 - np.stack([(g1 - g0) * ylab, 0 * ylab], 1)
    rows.append((g0, g1, na.mean(axis=0), np.median(np.linalg.norm(na, axis=1))))
print(tree, "convention:", "lab origin" if new else "cell centre")
for g0, g1, m, med in rows:
    print(f"  strain {g0:.2f} -> {g1:.2f}: mean non-affine displacement ({m[0]:+.2f}, {m[1]:+.2f}), median |.| {med:.2f}")
