"""Where the physics time goes: raw `mujoco.batch` speed of spread_mid's scene with parts of
the model switched off (one thread, B = 64, 5 substeps, interleaved rounds, best of 5).

    python tools/experiments/bench_physics_variants.py
"""

import re
import time

import mujoco
import mujoco.batch

import mh_mujoco


def main() -> None:
    env = mh_mujoco.make_env("spread_mid", num_envs=64, seed=0, flat=True)
    env.reset()
    xml, assets, start = env.scene.xml, env.scene.assets, env.real.qpos.copy()

    def variant(edit=None, text=xml):
        model = mujoco.MjModel.from_xml_string(text, assets)
        if edit:
            edit(model)
        return model

    def no_collision(body):
        def edit(model):
            for g in range(model.ngeom):
                if model.geom_bodyid[g] == model.body(body).id:
                    model.geom_contype[g] = model.geom_conaffinity[g] = 0

        return edit

    def no_floor(model):
        g = model.geom("floor").id
        model.geom_contype[g] = model.geom_conaffinity[g] = 0

    def euler(model):
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER

    models = {
        "scene": variant(),
        "no floor collision": variant(no_floor),
        "no wall collision": variant(no_collision("walls")),
        "no obstacle collision": variant(no_collision("obstacles")),
        "no contact sensors": variant(text=re.sub(r"<contact [^>]*/>", "", xml)),
        "Euler integrator": variant(euler),
    }
    batches = {name: mujoco.batch.Batch(m, nsim=64, nthread=1) for name, m in models.items()}
    best = dict.fromkeys(models, 0.0)
    for _ in range(5):
        for name, batch in batches.items():
            batch.reset()
            batch.qpos[:] = start
            begin = time.perf_counter()
            for _ in range(40):
                batch.step(nstep=5)
            best[name] = max(best[name], 40 * 64 / (time.perf_counter() - begin))
    for name, rate in best.items():
        print(f"{name:24s} {rate:9.0f} env steps/s  ({rate / best['scene']:.2f}x)")


if __name__ == "__main__":
    main()
