"""Probe rays for scene checks: the distance to the first triangle along each ray (device code)."""

import warp as wp

from kido_warp.kernels.factory import kernel_factory
from kido_warp.kernels.rays import make_closest_hit
from kido_warp.types import Features, SceneGeometry

wp.set_module_options({"enable_backward": False})


@kernel_factory
def make_first_hit_kernel(features: Features) -> wp.Kernel:
    """The probe kernel of a scene: with ``features.cutouts`` the rays pass the open texels of cut-outs, as the
    simulation's rays do (a sanity check or a glare visibility must see what the light sees)."""
    closest_hit = make_closest_hit(features)

    @wp.kernel(enable_backward=False, module="unique")
    def first_hit_distance(
        geo: SceneGeometry,
        origins: wp.array[wp.vec3],
        directions: wp.array[wp.vec3],
        t_max: float,
        t_out: wp.array[float],
    ):
        """``t_out[i]``: distance [m] from ``origins[i]`` along the unit ``directions[i]`` to the first (solid)
        triangle within ``t_max``, or −1 when none (the scene must have triangles)."""
        i = wp.tid()
        hit, t, _face, _normal = closest_hit(geo, origins[i], directions[i], t_max)
        t_out[i] = wp.where(hit, t, -1.0)

    return first_hit_distance
