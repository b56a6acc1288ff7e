"""RGB integrators: Mitsuba's ``path`` and rsd's faster ``direct`` (sun + sky + ambient).

``direct`` (the default on vectorised variants) traces per sample one camera ray, follows up to one
specular event through glass (thin dielectric windows reflect and transmit), and lights the first
non-specular hit by one emitter sample of the sun-and-sky emitter (with its shadow ray) plus an
ambient term ``albedo · ambient`` that stands in for inter-reflected sky light. It costs about half
of ``path`` at ``max_depth = 2`` and keeps shadows, sky colour, reflections in windows and textures,
which is what a depth student learns from. ``path`` (Mitsuba's unidirectional path tracer with MIS,
``max_depth`` bounces) is the physically complete reference; the scalar variant always uses it
(a Python integrator would run per sample there).
"""

from __future__ import annotations

from typing import Any

__all__ = ["INTEGRATORS", "integrator_dict", "register_integrators"]

#: Known integrators.
INTEGRATORS = ("direct", "path")
_registered: set[str] = set()


def _surface_flags(mi: Any) -> Any:
    """Surface data the integrator needs: position/normal, UVs (textures), shading frame (BSDFs);
    no UV derivatives, which ``RayFlags.All`` would also compute."""
    return mi.RayFlags.Minimal | mi.RayFlags.UV | mi.RayFlags.ShadingFrame


def register_integrators(mi: Any) -> None:
    """Register ``rsd_direct`` with Mitsuba for the active variant (idempotent)."""
    variant = mi.variant()
    if variant in _registered:
        return
    import drjit as dr

    class RsdDirect(mi.SamplingIntegrator):  # type: ignore[misc, name-defined]
        def __init__(self, props: Any) -> None:
            super().__init__(props)
            self.ambient = mi.Color3f(
                props.get("ambient_r", 0.0),
                props.get("ambient_g", 0.0),
                props.get("ambient_b", 0.0),
            )

        def sample(
            self, scene: Any, sampler: Any, ray: Any, medium: Any = None, active: Any = True
        ) -> Any:
            ray = mi.Ray3f(ray)
            active = mi.Bool(active)
            result = mi.Color3f(0.0)
            throughput = mi.Color3f(1.0)
            ctx = mi.BSDFContext()
            env = scene.environment()
            si = scene.ray_intersect(
                ray, ray_flags=_surface_flags(mi), coherent=True, active=active
            )
            for hop in range(2):
                miss = active & ~si.is_valid()
                if env is not None:
                    result += dr.select(miss, throughput * env.eval(si, miss), 0.0)
                active &= si.is_valid()
                bsdf = si.bsdf(ray)
                delta = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Delta)
                shade = active & ~delta
                ds, emitter_weight = scene.sample_emitter_direction(
                    si, sampler.next_2d(shade), True, shade
                )
                value = bsdf.eval(ctx, si, si.to_local(ds.d), shade)
                albedo = bsdf.eval_diffuse_reflectance(si, shade)
                result += dr.select(
                    shade, throughput * (value * emitter_weight + albedo * self.ambient), 0.0
                )
                if hop == 1:
                    break
                specular = active & delta
                bs, weight = bsdf.sample(
                    ctx, si, sampler.next_1d(specular), sampler.next_2d(specular), specular
                )
                throughput *= dr.select(specular, weight, 0.0)
                ray = si.spawn_ray(si.to_world(bs.wo))
                active = specular
                si = scene.ray_intersect(
                    ray, ray_flags=_surface_flags(mi), coherent=False, active=active
                )
            return result, mi.Bool(True), []

        def to_string(self) -> str:
            return "RsdDirect[]"

    mi.register_integrator("rsd_direct", lambda props: RsdDirect(props))
    _registered.add(variant)


def integrator_dict(
    mi: Any, name: str, *, max_depth: int, ambient: tuple[float, float, float]
) -> dict[str, Any]:
    """The Mitsuba dict of integrator ``name`` ("direct" falls back to "path" on scalar variants)."""
    if name == "direct" and not mi.variant().startswith("scalar"):
        register_integrators(mi)
        return {
            "type": "rsd_direct",
            "ambient_r": ambient[0],
            "ambient_g": ambient[1],
            "ambient_b": ambient[2],
        }
    return {"type": "path", "max_depth": int(max_depth)}
