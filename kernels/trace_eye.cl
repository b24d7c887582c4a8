/* Stage: the eye pass (ALGORITHM.md Part A.1, Part B §3 "delta surfaces on the eye path").
 *
 * One work-item per pixel and sample: work-item i traces sample sub + i / P of pixel i % P (P pixels;
 * `nsub` samples, so nsub · P work-items; the shared eye pass has nsub = 1). A camera ray, jittered in the pixel (box filter; point sub + i / P of the pixel's stratified
 * camera pair in the pass, common/qmc.h) unless `centre`,
 * followed through delta events (mirror, dielectric by Fresnel choice, null interfaces, a
 * smooth plastic's coat when its lobe choice takes it) to the first non-delta surface hit x_s (with `centre`, the slicing pass of §6: to the first non-null
 * surface). Inputs: scene, camera, seed/pass/sub/nsub (RNG key (seed, pass, pixel, STREAM_EYE,
 * sub + i / P); sub > 0: the direct layer's further samples of a pass, vrlcl/direct.py), max_seg.
 * Outputs, indexed by the work-item i (= the pixel when nsub = 1): segs[i * max_seg + k], k < hits[i].nseg, the eye segments inside scattering
 * media (origin, direction, length, medium, chain throughput up to the origin); hits[pixel], the
 * chain's end (shape = -1 if it escaped or was absorbed; throughput includes the transmittance
 * of every piece of the chain); emitted[i] (RGB), the emission term E: Le × throughput of
 * every emitter the chain reaches (area lights one-sided, as in Mitsuba 3; the
 * environment, constant or envmap, when it leaves the scene); counts[0] += the
 * pieces in scattering media beyond max_seg. A chain with n > max_seg such pieces keeps max_seg of
 * them by reservoir sampling, each piece with probability max_seg / n, their throughput weighted
 * by n / max_seg: V and D stay unbiased, a little noisier there (reported in the sidecar);
 * counts[1] += 1 per work-item with gather work (an eye segment or a surface end) whose slice_of
 * entry is < 0: such pixels need the fallback clustering in this pass (§11); counts[2] += the
 * chain's ray queries (vrlcl/allocation.py's cost of a direct sample's own chain). */
#include "common/scene.h"
#include "common/rng.h"
#include "common/qmc.h"
#include "common/camera.h"
#include "geometry/intersect.h"
#include "vrl/media.h"
#include "surface/texture.h"
#include "lights/emitters.h"

#define STREAM_EYE 2u
#define MAX_CHAIN 32

__kernel void trace_eye(SCENE_ARGS, __global const Camera* cam_in, uint seed, uint pass, uint sub,
                        int nsub, int centre, int max_seg, __global EyeSegment* segs,
                        __global EyeHit* hits, __global float* emitted,
                        __global const int* slice_of, __global int* counts)
{
    int item = get_global_id(0);
    SCENE_INIT(s);
    Camera cam = *cam_in;
    int P = cam.width * cam.height;
    if (item >= P * nsub) return;
    int pix = item % P;
    uint k = sub + (uint)(item / P);
    Rng rng = rng_init(seed, pass, (uint)pix, STREAM_EYE, k);
    /* the jitter: point k of the pixel's stratified camera pair in this pass (common/qmc.h) */
    float2 jit = centre ? (float2)(0.5f) : qmc_sample(qmc_pair(seed, pass, (uint)pix, QMC_D_CAMERA, 1u), k, 1);
    float jx = jit.x, jy = jit.y;
    float3 o = (float3)(cam.ox, cam.oy, cam.oz);
    float3 d = camera_ray_dir(&cam, pix, jx, jy);
    int medium = cam.medium;
    float3 beta = (float3)(1.0f), le = (float3)(0.0f);
    int nseg = 0, npiece = 0;   /* segments kept, pieces in scattering media met */
    __global EyeSegment* myseg = segs + (size_t)item * max_seg;
    EyeHit eh;
    eh.shape = -1; eh.nseg = 0; eh.medium = medium; eh.prim = 0;
    eh.px = eh.py = eh.pz = 0.0f; eh.nx = eh.ny = eh.nz = 0.0f; eh.wox = eh.woy = eh.woz = 0.0f;

    int rays = 0;
    for (int depth = 0; depth < MAX_CHAIN; ++depth) {
        Hit hit;
        int found = scene_intersect(&s, o, d, INFINITY, &hit);
        ++rays;
        float t = found ? hit.t : (medium != NO_MEDIUM ? scene_exit_distance(&s, o, d) : 0.0f);
        if (medium != NO_MEDIUM && t > 0.0f) {
            Medium m = s.media[medium];
            float3 ss = medium_sigma_s(m);
            int scatters = ss.x > 0.0f || ss.y > 0.0f || ss.z > 0.0f;
            if (scatters) {
                /* reservoir sampling (Vitter's algorithm R): once max_seg slots are full, the
                   n-th piece takes a random slot with probability max_seg / n, so that every
                   piece of the chain ends up kept with probability max_seg / n_total */
                int slot = nseg;
                if (++npiece > max_seg) {
                    slot = (int)(rng_next(&rng) * (float)npiece);
                    slot = min(slot, npiece - 1);
                } else {
                    ++nseg;
                }
                if (slot < max_seg) {
                    __global EyeSegment* sg = myseg + slot;
                    sg->ox = o.x; sg->oy = o.y; sg->oz = o.z; sg->dx = d.x; sg->dy = d.y; sg->dz = d.z;
                    sg->length = t; sg->medium = medium; sg->tr = beta.x; sg->tg = beta.y; sg->tb = beta.z;
                    sg->pixel = pix;
                }
            }
            beta *= hom_transmittance(medium_sigma_t(m), t);
        }
        if (!found) {                                        /* escaped: E of the environment */
            if (s.info.env >= 0 && medium == NO_MEDIUM) le += beta * env_radiance(&s, d);
            break;
        }
        __global const Shape* sh = &s.shapes[hit.shape];
        __global const Bsdf* b = &s.bsdfs[sh->bsdf];
        float3 x = o + hit.t * d;
        if (sh->emitter >= 0 && dot(hit.n, d) < 0.0f) {      /* E: one-sided area emitter */
            __global const Emitter* em = &s.emitters[sh->emitter];
            le += beta * (float3)(em->radiance[0], em->radiance[1], em->radiance[2]);
        }
        /* smooth plastic: its lobe first; the specular one is a delta event of the chain */
        SurfColor c = surf_color(&s, b, hit.shape, hit.prim, x);
        float3 d_coat, w_lobe;
        int coat = !centre && b->type == BSDF_PLASTIC
            && plastic_lobe(b, c, hit.n, d, rng_next(&rng), &d_coat, &w_lobe);
        if (!centre && b->type == BSDF_PLASTIC) beta *= w_lobe;
        if (coat) {
            medium = medium_after(sh, hit.n, d_coat, medium);
            o = offset_ray(x, hit.n, d_coat);
            d = d_coat;
        } else {
            /* x_s: the first non-delta hit; the slicing pass (centre) stops at the first real,
               non-null surface instead (§6), so pixels seen through glass are sliced where the
               eye enters it, not by wherever the refracted ray ends up */
            if (centre ? b->type != BSDF_NULL : !bsdf_is_delta(b->type)) {
                eh.shape = hit.shape; eh.prim = hit.prim; eh.medium = medium;
                eh.px = x.x; eh.py = x.y; eh.pz = x.z;
                eh.nx = hit.n.x; eh.ny = hit.n.y; eh.nz = hit.n.z;
                eh.wox = -d.x; eh.woy = -d.y; eh.woz = -d.z;
                break;
            }
            if (!surface_continue(sh, b, c, hit.n, x, 1, &rng, &o, &d, &beta, &medium)) break;
        }
        if (depth >= 8) {                                    /* Russian roulette on long chains */
            float q = max3(beta);
            q = q < 0.95f ? q : 0.95f;
            if (rng_next(&rng) >= q) { beta = (float3)(0.0f); break; }
            beta /= q;
        }
    }
    if (npiece > max_seg) {
        /* the kept pieces stand for all of them (Horvitz–Thompson weight n / max_seg): V and D
           sum their terms over the segments, so the sum stays unbiased */
        float wk = (float)npiece / (float)max_seg;
        for (int k = 0; k < max_seg; ++k) {
            myseg[k].tr *= wk; myseg[k].tg *= wk; myseg[k].tb *= wk;
        }
        atomic_add(counts, npiece - max_seg);
    }
    if (rays > 0) atomic_add(counts + 2, rays);
    eh.nseg = nseg;
    if ((nseg > 0 || eh.shape >= 0) && slice_of[pix] < 0) atomic_inc(counts + 1);
    eh.tr = beta.x; eh.tg = beta.y; eh.tb = beta.z;
    hits[item] = eh;
    emitted[3 * item + 0] = le.x; emitted[3 * item + 1] = le.y; emitted[3 * item + 2] = le.z;
}
