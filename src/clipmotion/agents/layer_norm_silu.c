/* LayerNorm followed by SiLU over the last axis, forward and backward, for fp32 rows.
 *
 *   xhat = (x - mean(x)) / sqrt(var(x) + eps)        per row of d values
 *   y    = w * xhat + b                               w, b: one (d,) vector per member
 *   out  = y * sigmoid(y)
 *
 * x holds k members of r rows each, (k, r, d) contiguous; member m uses w[m], b[m]
 * (k = 1: one affine for every row, nn.LayerNorm's case). Rows of a few hundred floats
 * stay in L1, so each row is read a few times instead of being written between passes;
 * the exponential is inlined so that the compiler vectorises every loop. Built by
 * clipmotion/agents/fused.py with the system C compiler; see that module for the maths
 * of the backward pass and the tests that compare both with torch.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

/* e^x, ~1 ulp for |x| <= 87: 2^n * e^r, r = x - n ln2 in [-ln2/2, ln2/2], degree-6 Taylor. */
static inline float exp_inline(float x) {
  x = x < -87.f ? -87.f : (x > 87.f ? 87.f : x);
  float n = rintf(x * 1.44269504f);
  float r = x - n * 0.693145752f - n * 1.42860677e-6f; /* ln2 split in two for accuracy */
  float p = 1.f + r * (1.f + r * (0.5f + r * (1.f / 6 + r * (1.f / 24 + r * (1.f / 120 + r * (1.f / 720))))));
  int32_t bits = ((int32_t)n + 127) << 23;
  float scale;
  memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

void layer_norm_silu_forward(const float *restrict x, const float *restrict w, const float *restrict b,
                             float *restrict out, float *restrict xhat, float *restrict rstd,
                             int64_t k, int64_t r, int64_t d, float eps) {
  for (int64_t m = 0; m < k; m++) {
    const float *wm = w + m * d, *bm = b + m * d;
    for (int64_t i = 0; i < r; i++) {
      int64_t row = m * r + i;
      const float *xr = x + row * d;
      float *xh = xhat + row * d, *o = out + row * d;
      float sum = 0.f;
      for (int64_t j = 0; j < d; j++) sum += xr[j];
      float mean = sum / (float)d, var = 0.f;
      for (int64_t j = 0; j < d; j++) {
        float c = xr[j] - mean;
        var += c * c;
      }
      float rs = 1.f / sqrtf(var / (float)d + eps);
      rstd[row] = rs;
      for (int64_t j = 0; j < d; j++) {
        float h = (xr[j] - mean) * rs;
        float y = h * wm[j] + bm[j];
        xh[j] = h;
        o[j] = y / (1.f + exp_inline(-y));
      }
    }
  }
}

/* grad: dL/d(out), (k, r, d). Writes dL/dx (k, r, d) and dL/dw, dL/db (k, d). */
void layer_norm_silu_backward(const float *restrict grad, const float *restrict xhat, const float *restrict rstd,
                              const float *restrict w, const float *restrict b, float *restrict gx,
                              float *restrict gw, float *restrict gb, int64_t k, int64_t r, int64_t d) {
  memset(gw, 0, sizeof(float) * (size_t)(k * d));
  memset(gb, 0, sizeof(float) * (size_t)(k * d));
  for (int64_t m = 0; m < k; m++) {
    const float *wm = w + m * d, *bm = b + m * d;
    float *gwm = gw + m * d, *gbm = gb + m * d;
    for (int64_t i = 0; i < r; i++) {
      int64_t row = m * r + i;
      const float *g = grad + row * d, *xh = xhat + row * d;
      float *gxr = gx + row * d;
      float s1 = 0.f, s2 = 0.f;
      for (int64_t j = 0; j < d; j++) {
        float y = xh[j] * wm[j] + bm[j];
        float sg = 1.f / (1.f + exp_inline(-y));
        float dy = g[j] * sg * (1.f + y * (1.f - sg)); /* silu'(y) = s (1 + y (1 - s)) */
        float gh = dy * wm[j];
        gwm[j] += dy * xh[j];
        gbm[j] += dy;
        gxr[j] = gh;
        s1 += gh;
        s2 += gh * xh[j];
      }
      float rs = rstd[row], m1 = s1 / (float)d, m2 = s2 / (float)d;
      for (int64_t j = 0; j < d; j++) gxr[j] = rs * (gxr[j] - m1 - xh[j] * m2);
    }
  }
}
