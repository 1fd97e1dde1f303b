"""Direct-light kernel: irradiance at every measuring point from a range of luminaires (exact for point sources).

The backward pass stays enabled: the optimiser differentiates it w.r.t. luminaire position, rotation and scale
(``LuminaireTable`` arrays created with ``requires_grad``).
"""

import warp as wp

from kido_warp.kernels.factory import kernel_factory
from kido_warp.kernels.luminaire import make_luminaires_irradiance
from kido_warp.types import Features, LuminaireTable, SceneGeometry


@kernel_factory
def make_direct_kernel(features: Features) -> wp.Kernel:
    """Kernel ``(geo, lum, first, stop, points, normals, e_out)``, one thread per point, specialised on ``features``.

    ``e_out[i]`` receives the direct irradiance (vec3, channel convention of ``kido_warp.types``) of luminaires
    ``first … stop − 1`` at ``points[i]`` with one-sided normal ``normals[i]``, luminous openings sampled over
    their area in the near field; launch it on array views to cover a chunk of points.
    """
    luminaires_irradiance = make_luminaires_irradiance(features, area=True)

    @wp.kernel(module="unique")
    def direct_irradiance(
        # Scene:
        geo: SceneGeometry,
        lum: LuminaireTable,
        first: int,
        stop: int,
        # In:
        points: wp.array[wp.vec3],
        normals: wp.array[wp.vec3],
        # Out:
        e_out: wp.array[wp.vec3],
    ):
        i = wp.tid()
        e_out[i] = luminaires_irradiance(geo, lum, first, stop, points[i], normals[i])

    return direct_irradiance
