#!/bin/sh
# test_lit_reference.sh - svo-accuracy lit, the reference of the lit image (issue 15), checked
# against closed forms on volumes of known layout (tests/lit_fixture.c writes them with the
# tests' own .svol encoder; svo-pack packs them), and lit-compare and the options' refusals.
#
# The slab: 16 x 16 x 2 voxels of density 1, placed by svo-view in x, y in [-4, 4] x [1, 9],
# z in [-0.5, 0.5] (thickness L = 1), seen from (0, 5, 20) toward -z. A pixel's ray d has
# mu = -d.z = 1 / sqrt(1 + sx^2 + sy^2) and crosses the slab's front and back faces (the
# fov keeps every pixel inside), over the length L / mu: tau_c = sigma L / mu. With the
# directional light along the view (--light-dir 0,0,1: the light behind the camera, its
# light travelling along -z), a point at depth z below the front face has T_light =
# exp(-sigma z), and along the ray z = mu s, so with A the albedo, E the light colour,
# p = HG(g, cos) * 4 pi at cos = w_in . w_out = -mu, a the ambient and b the background:
#   C = A p E integral_0^(L/mu) sigma e^(-sigma s) e^(-sigma mu s) ds + A a (1 - e^-tau_c) + e^-tau_c b
#     = A p E (1 - e^(-(1 + mu) tau_c)) / (1 + mu) + A a (1 - e^-tau_c) + e^-tau_c b
# (head-on, mu = 1: A p E (1 - e^(-2 tau)) / 2 + ...). Lit from behind (--light-dir 0,0,-1),
# T_light = exp(-sigma (L - z)) and cos = +mu:
#   C = A p E e^(-sigma L) (1 - e^-q) / (1 - mu) + A a (1 - e^-tau_c) + e^-tau_c b,
#   q = sigma L (1 - mu) / mu   (head-on: A p E tau e^-tau + ...).
# The reference's sum takes T_light at each sub-interval's midpoint: head-on, with M equal
# sub-intervals of optical depth x = tau / M, it sums exactly to
#   front: A p E (1 - e^(-2 tau)) / (2 cosh(x / 2)),   back: A p E tau e^-tau sinh(x/2) / (x/2)
# (checked at the default 16 per voxel), and to the integrals above within x^2 / 8 relative
# (checked with 1024 per voxel on every pixel; 1e-6 relative asked of both).
set -u
bin="$SVO_BINARY_DIR/bin"
fails=0
ok() { echo "ok   $*"; }
bad() { echo "FAIL $*"; fails=$((fails + 1)); }
check() { d=$1; shift; if "$@"; then ok "$d"; else bad "$d"; fi; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
acc="$bin/svo-accuracy"

# vol NAME NX,NY,NZ BOX...: $tmp/NAME.svo from lit_fixture's boxes.
vol() {
    name=$1
    shift
    "$bin/lit_fixture" "$tmp/$name.svol" "$@" && "$bin/svo-pack" -q "$tmp/$name.svol" -o "$tmp/$name.svo"
}
# pixels FILE.pfm: "i j r g b" per pixel (j = 0 the top row); "Pf" gives "i j tau".
pixels() {
    set -- "$1" $(sed -n 2p "$1") "$(sed -n 1p "$1")"
    if [ "$4" = PF ]; then n=3; else n=1; fi
    tail -c $(($2 * $3 * 4 * n)) "$1" | od -An -v -t f4 -w$((4 * n)) |
        awk -v w="$2" -v h="$3" '{ k = NR - 1; $1 = (k % w) " " (h - 1 - int(k / w)) " " $1; print }'
}
# The slab's camera: head-on along -z; every pixel's ray crosses the front and back faces.
slab_cam="--eye 0,5,20 --target 0,5,0 --fov 15 --size 9x7"

vol slab 16,16,2 0,0,0,16,16,2,1 || bad "lit_fixture and svo-pack: the slab"

# (b) the front-lit slab against its closed form, g = 0 and 0.5.
closed='
function hg(g, c,   k) { k = 1 + g * g - 2 * g * c; return (1 - g * g) / (k * sqrt(k)) }
BEGIN { pi = atan2(0, -1); th = sin(pi * fov / 360) / cos(pi * fov / 360)
        bg[1] = 0.18; bg[2] = 0.22; bg[3] = 0.30; A = 0.9; amb = 0.15; worst = 0 }
{   sx = (2 * $1 + 1 - 9) / 9 * th * 9 / 7; sy = (7 - 2 * $2 - 1) / 7 * th
    mu = 1 / sqrt(1 + sx * sx + sy * sy); tc = sig * L / mu
    if (side == "front") s = A * hg(g, -mu) * (1 - exp(-(1 + mu) * tc)) / (1 + mu)
    else { q = sig * L * (1 - mu) / mu
           f = q < 1e-9 ? 1 - q / 2 : (1 - exp(-q)) / q
           s = A * hg(g, mu) * exp(-sig * L) * (sig * L / mu) * f }
    if (disc && $1 == 4 && $2 == 3) { x = sig * L / (2 * 16)    # head-on, 2 voxels of 16
        s = side == "front" ? A * hg(g, -1) * (1 - exp(-2 * sig * L)) / (exp(x / 2) + exp(-x / 2)) \
                            : A * hg(g, 1) * sig * L * exp(-sig * L) * (exp(x / 2) - exp(-x / 2)) / x }
    if (disc && !($1 == 4 && $2 == 3)) next
    for (c = 1; c <= 3; c++) { e = s + A * amb * (1 - exp(-tc)) + exp(-tc) * bg[c]
        r = $(c + 2) - e; r = (r < 0 ? -r : r) / e; if (r > worst) worst = r; n++ } }
END { printf "%d values, worst relative error %.3g\n", n, worst; exit !(n > 0 && worst <= 1e-6) }'
# against DESC FILE SIGMA G SIDE DISCRETE [L FOV]: the closed form above, on every pixel of a
# 9x7 image (DISCRETE 0) or the head-on centre pixel's exact sum at 16 per voxel (DISCRETE 1).
against() {
    msg=$(pixels "$2" | awk -v sig="$3" -v g="$4" -v side="$5" -v disc="$6" -v L="${7:-1}" \
        -v fov="${8:-15}" "$closed")
    if [ $? -eq 0 ]; then ok "$1: $msg"; else bad "$1: ${msg:-no pixels}"; fi
}
for g in 0 0.5; do
    "$acc" lit "$tmp/slab.svo" $slab_cam --light-dir 0,0,1 --sigma-scale 1.5 --phase-g $g \
        --subsamples 1024 -o "$tmp/front$g.pfm" || bad "lit: the front-lit slab, g $g"
    against "(b) front-lit slab, g $g, 1024 per voxel, the integral" "$tmp/front$g.pfm" 1.5 $g front 0
    "$acc" lit "$tmp/slab.svo" $slab_cam --light-dir 0,0,1 --sigma-scale 1.5 --phase-g $g \
        -o "$tmp/front16_$g.pfm" || bad "lit: the front-lit slab, g $g, 16 per voxel"
    against "(b) front-lit slab, g $g, 16 per voxel, the exact sum (centre)" "$tmp/front16_$g.pfm" 1.5 $g front 1
done

# (b) the same, lit from behind (the light beyond the slab, shining toward the camera).
for g in 0 0.9; do
    "$acc" lit "$tmp/slab.svo" $slab_cam --light-dir 0,0,-1 --sigma-scale 1.5 --phase-g $g \
        --subsamples 1024 -o "$tmp/back$g.pfm" || bad "lit: the backlit slab, g $g"
    against "(b) backlit slab, g $g, 1024 per voxel, the integral" "$tmp/back$g.pfm" 1.5 $g back 0
    "$acc" lit "$tmp/slab.svo" $slab_cam --light-dir 0,0,-1 --sigma-scale 1.5 --phase-g $g \
        -o "$tmp/back16_$g.pfm" || bad "lit: the backlit slab, g $g, 16 per voxel"
    against "(b) backlit slab, g $g, 16 per voxel, the exact sum (centre)" "$tmp/back16_$g.pfm" 1.5 $g back 1
done
# A single voxel (a 1^3 grid: the whole 8^3 box, z in [-4, 4]), head-on, front-lit: the
# slab's form with L = 8 (every pixel's ray crosses the front and back faces at fov 10).
vol one 1,1,1 0,0,0,1,1,1,1 || bad "lit_fixture and svo-pack: one voxel"
"$acc" lit "$tmp/one.svo" --eye 0,5,20 --target 0,5,0 --fov 10 --size 9x7 --light-dir 0,0,1 \
    --sigma-scale 0.2 --subsamples 4096 -o "$tmp/one.pfm" || bad "lit: one voxel"
against "(b) one voxel, front-lit, 4096 per voxel, the integral" "$tmp/one.pfm" 0.2 0 front 0 8 10

# (b) the slab under lights whose shadow rays cross voxels obliquely, against a quadrature of
# the exact geometry (4000 midpoint steps along each camera ray through the slab's box; the
# light's optical depth sigma times the length of the segment to the light, or of the ray
# toward it, inside the box): a point light in front, one inside the smoke, a tilted
# directional light.
quad='
function hg(g, c,   k) { k = 1 + g * g - 2 * g * c; return (1 - g * g) / (k * sqrt(k)) }
function inside(p1, p2, p3, d1, d2, d3, t1,   t0, a, p, d, ta, tb, x) {  # length in the box
    t0 = 0
    for (a = 1; a <= 3; a++) {
        p = a == 1 ? p1 : a == 2 ? p2 : p3; d = a == 1 ? d1 : a == 2 ? d2 : d3
        if (d == 0) { if (p < lo[a] || p > hi[a]) return 0; continue }
        ta = (lo[a] - p) / d; tb = (hi[a] - p) / d; if (ta > tb) { x = ta; ta = tb; tb = x }
        if (ta > t0) t0 = ta; if (tb < t1) t1 = tb }
    return t1 > t0 ? t1 - t0 : 0 }
BEGIN { pi = atan2(0, -1); th = sin(pi * 15 / 360) / cos(pi * 15 / 360)
        lo[1] = -4; hi[1] = 4; lo[2] = 1; hi[2] = 9; lo[3] = -0.5; hi[3] = 0.5
        bg[1] = 0.18; bg[2] = 0.22; bg[3] = 0.30; A = 0.9; amb = 0.15; M = 4000; worst = 0
        split(light, l, ","); if (dir) { n = sqrt(l[1] ^ 2 + l[2] ^ 2 + l[3] ^ 2); for (a = 1; a <= 3; a++) l[a] /= n } }
{   sx = (2 * $1 + 1 - 9) / 9 * th * 9 / 7; sy = (7 - 2 * $2 - 1) / 7 * th
    n = sqrt(1 + sx * sx + sy * sy); d1 = sx / n; d2 = sy / n; d3 = -1 / n
    s0 = (0.5 - 20) / d3; s1 = (-0.5 - 20) / d3; ds = (s1 - s0) / M; sc = 0
    for (k = 0; k < M; k++) {
        s = s0 + (k + 0.5) * ds; x1 = d1 * s; x2 = 5 + d2 * s; x3 = 20 + d3 * s
        if (dir) { w1 = -l[1]; w2 = -l[2]; w3 = -l[3]; tl = inside(x1, x2, x3, l[1], l[2], l[3], 1e9) }
        else { v1 = l[1] - x1; v2 = l[2] - x2; v3 = l[3] - x3; r = sqrt(v1 * v1 + v2 * v2 + v3 * v3)
               w1 = -v1 / r; w2 = -v2 / r; w3 = -v3 / r; tl = inside(x1, x2, x3, v1 / r, v2 / r, v3 / r, r) }
        sc += sig * ds * exp(-sig * (s - s0)) * A * hg(g, -(w1 * d1 + w2 * d2 + w3 * d3)) * exp(-sig * tl) }
    tc = sig * (s1 - s0)
    for (c = 1; c <= 3; c++) { e = sc + A * amb * (1 - exp(-tc)) + exp(-tc) * bg[c]
        r = $(c + 2) - e; r = (r < 0 ? -r : r) / e; if (r > worst) worst = r; nv++ } }
END { printf "%d values, worst relative error %.3g\n", nv, worst; exit !(nv > 0 && worst <= 1e-6) }'
for case in "point 1,6,3" "point 0.3,5.2,0.1" "directional 0.6,0.3,1"; do
    set -- $case
    if [ $1 = point ]; then opt=--light; else opt=--light-dir; fi
    "$acc" lit "$tmp/slab.svo" $slab_cam $opt $2 --sigma-scale 1.5 --phase-g 0.5 --subsamples 1024 \
        -o "$tmp/q.pfm" || bad "lit: the slab, $case"
    msg=$(pixels "$tmp/q.pfm" | awk -v sig=1.5 -v g=0.5 -v light=$2 -v dir=$([ $1 = point ]; echo $?) "$quad")
    if [ $? -eq 0 ]; then ok "(b) slab, $1 light $2, g 0.5, against the quadrature: $msg"
    else bad "(b) slab, $1 light $2, g 0.5, against the quadrature: ${msg:-no pixels}"; fi
done

# (c) the phase's order: forward scattering (g > 0) is the brightest when the light is
# behind the smoke, backward (g < 0) when it is behind the camera; on every pixel, channel.
for side in back front; do
    if [ $side = back ]; then dir=0,0,-1; else dir=0,0,1; fi
    for g in -0.9 0 0.9; do
        "$acc" lit "$tmp/slab.svo" $slab_cam --light-dir $dir --sigma-scale 1.5 --phase-g $g \
            -o "$tmp/order_$side$g.pfm" || bad "lit: $side-lit slab, g $g"
        pixels "$tmp/order_$side$g.pfm" >"$tmp/order_$side$g.txt"
    done
    check "(c) $side-lit slab: g 0.9 vs 0 vs -0.9 in order on every pixel" \
        awk -v side=$side 'FNR == 1 { f++ } { v[f, FNR] = $3 " " $4 " " $5; n = FNR }
            END { for (k = 1; k <= n; k++) { split(v[1, k], a); split(v[2, k], b); split(v[3, k], c)
                      for (ch = 1; ch <= 3; ch++) {
                          if (side == "back" && !(c[ch] > b[ch] && b[ch] > a[ch])) exit 1
                          if (side == "front" && !(a[ch] > b[ch] && b[ch] > c[ch])) exit 1 } }
                  exit !(n == 63) }' "$tmp/order_$side-0.9.txt" "$tmp/order_${side}0.txt" "$tmp/order_${side}0.9.txt"
done

# (a) albedo 0: no light scattered, C = T_cam * background, T_cam = e^-tau of svo-accuracy
# ref (the same file, default camera and sigma), and --lighting absorb: today's image, the
# smoke (0.92, 0.92, 0.94) over the background at opacity 1 - e^-tau. Noise, and blocks in a
# grid with empty margins and odd dims.
"$bin/svo-gen" --res 64 -q -o "$tmp/noise.svol" && "$bin/svo-pack" -q "$tmp/noise.svol" -o "$tmp/noise.svo" ||
    bad "svo-gen and svo-pack: the noise"
vol blocks 20,12,9 2,3,1,15,9,7,0.5 6,5,2,9,11,8,3 12,1,4,19,4,6,0.01 || bad "lit_fixture: blocks"
for v in noise blocks; do
    "$acc" ref "$tmp/$v.svo" --size 64x48 -o "$tmp/${v}_tau.pfm" || bad "ref: $v"
    "$acc" lit "$tmp/$v.svo" --size 64x48 --albedo 0 -o "$tmp/${v}_a0.pfm" || bad "lit --albedo 0: $v"
    "$acc" lit "$tmp/$v.svo" --size 64x48 --lighting absorb -o "$tmp/${v}_abs.pfm" || bad "lit --lighting absorb: $v"
    pixels "$tmp/${v}_tau.pfm" >"$tmp/${v}_tau.txt"
    pixels "$tmp/${v}_a0.pfm" >"$tmp/${v}_a0.txt"
    pixels "$tmp/${v}_abs.pfm" >"$tmp/${v}_abs.txt"
    msg=$(awk 'FNR == 1 { f++ } f == 1 { tau[FNR] = $3; next }
        { t = exp(-tau[FNR]); split("0.18 0.22 0.30", bg, " "); split("0.92 0.92 0.94", sm, " ")
          for (c = 1; c <= 3; c++) {
              e = f == 2 ? t * bg[c] : sm[c] * (1 - t) + t * bg[c]
              d = $(c + 2) - e; d = d < 0 ? -d : d; if (d > w[f]) w[f] = d }
          if (f == 2 && tau[FNR] > 0.1) smoky++ }
        END { printf "albedo 0 worst %.3g, absorb worst %.3g, %d pixels with tau > 0.1", w[2], w[3], smoky
              exit !(w[2] <= 1e-6 && w[3] <= 1e-6 && smoky > 100) }' \
        "$tmp/${v}_tau.txt" "$tmp/${v}_a0.txt" "$tmp/${v}_abs.txt")
    if [ $? -eq 0 ]; then ok "(a) $v: e^-tau of ref times the background: $msg"; else bad "(a) $v: $msg"; fi
done

# (d) no NaN or Inf for densities 1e-30 and 1e30 (default sigma; sigma 1: optical depths
# of 1e-30 and 1e30), the light at the box's corner, at its centre (a lattice corner),
# 1e5 away, or directional. At sigma 1 the thin smoke is the background (within 1e-6) and
# the dense one A * ambient where it is hit: its first sub-interval absorbs all, in shadow.
for dens in 1e-30 1e30; do
    vol "d$dens" 4,4,4 0,0,0,4,4,4,$dens || bad "lit_fixture: density $dens"
    for light in "--light 4,9,4" "--light 0,5,0" "--light 1e5,1e5,1e5" "--light-dir 1,1,1"; do
        for sig in default 1; do
            so=""
            [ $sig = default ] || so="--sigma-scale $sig"
            out="$tmp/d.pfm"
            "$acc" lit "$tmp/d$dens.svo" --size 32x24 $light $so --phase-g 0.99 -o "$out" ||
                bad "lit: density $dens, $light, sigma $sig"
            msg=$(pixels "$out" | awk -v dens=$dens -v sig=$sig '
                { for (c = 3; c <= 5; c++) if ($c ~ /nan|inf/ || !($c >= 0)) bad++
                  if (sig != 1) next
                  if (dens == 1e-30) { split("0.18 0.22 0.30", bg, " ")
                      for (c = 1; c <= 3; c++) { d = $(c + 2) - bg[c]; if (d > 1e-6 || d < -1e-6) off++ } }
                  else { isbg = $3 == 0.18 && $4 == 0.22 && $5 == 0.3
                      d = $3 - 0.135; d = d < 0 ? -d : d
                      if (isbg) nbg++; else if (d <= 1e-6 && $3 == $4 && $4 == $5) nsm++; else off++ } }
                END { printf "%d bad values, %d off the expected", bad, off
                      if (dens == 1e30 && sig == 1) printf " (%d smoke, %d background pixels)", nsm, nbg
                      exit !(NR == 768 && bad == 0 && off == 0 && (dens != 1e30 || sig != 1 || (nsm > 50 && nbg > 50))) }')
            if [ $? -eq 0 ]; then ok "(d) density $dens, $light, sigma $sig: $msg"
            else bad "(d) density $dens, $light, sigma $sig: $msg"; fi
        done
    done
done

# A point light 1e5 away is all but the directional light from there; the image does not
# depend on the threads.
"$acc" lit "$tmp/blocks.svo" --size 32x24 --light 1e5,2e5,-1e5 -o "$tmp/far.pfm" &&
    "$acc" lit "$tmp/blocks.svo" --size 32x24 --light-dir 1,2,-1 -o "$tmp/dir.pfm" &&
    "$acc" lit "$tmp/blocks.svo" --size 32x24 --light-dir 1,2,-1 --threads 1 -o "$tmp/dir1.pfm" &&
    "$acc" lit "$tmp/blocks.svo" --size 32x24 --light-dir 1,2,-1 --threads 3 -o "$tmp/dir3.pfm" ||
    bad "lit: the far and directional lights"
line=$("$acc" lit-compare "$tmp/far.pfm" "$tmp/dir.pfm" --max-abs 1e-3)
check "lit-compare: a point light 1e5 away vs directional within 1e-3 ($line)" [ $? -eq 0 ]
check "lit: --threads 1 and 3 give the same bytes" cmp -s "$tmp/dir1.pfm" "$tmp/dir3.pfm"

# lit-compare: equal images, a difference, refusals.
check "lit-compare: an image against itself prints 0,0,0,0,inf,0,0" \
    sh -c '[ "$("$1" lit-compare "$2" "$2" --max-abs 0)" = "0,0,0,0,inf,0,0" ]' _ "$acc" "$tmp/dir.pfm"
line=$("$acc" lit-compare "$tmp/order_back0.pfm" "$tmp/order_back0.9.pfm" --max-abs 1e-3 2>/dev/null)
check "lit-compare --max-abs: exit 1 past the limit ($line)" [ $? -eq 1 ]
check "lit-compare: the worst pixel of a backlit slab, g 0 vs 0.9, is the centre (head-on)" \
    sh -c 'echo "$1" | awk -F, "{ exit !(\$6 == 4 && \$7 == 3 && \$4 > 0 && \$5 + 0 > 0) }"' _ "$line"
code() { "$@" >/dev/null 2>"$tmp/err"; echo $?; }
check "lit-compare: a 1-channel PFM is refused (exit 1)" [ "$(code "$acc" lit-compare "$tmp/noise_tau.pfm" "$tmp/dir.pfm")" = 1 ]
check "lit-compare: sizes differ (exit 1)" [ "$(code "$acc" lit-compare "$tmp/front0.pfm" "$tmp/dir.pfm")" = 1 ]
check "lit-compare: a bad --max-abs (exit 2)" [ "$(code "$acc" lit-compare "$tmp/dir.pfm" "$tmp/dir.pfm" --max-abs x)" = 2 ]

# lit's refusals: one line each, exit 2 for options, 1 for files.
s="$tmp/slab.svo"
while IFS='|' read -r want args; do
    # shellcheck disable=SC2086
    got=$(code "$acc" lit $args)
    check "lit $args: exit $want, one line ($(head -n1 "$tmp/err"))" \
        [ "$got" = "$want" ] && [ "$(wc -l <"$tmp/err")" -eq 1 ]
done <<EOT
2|$s --size 8x8
2|$s -o $tmp/x.pfm
2|--size 8x8 -o $tmp/x.pfm
2|$s --size 8x8 -o $tmp/x.pfm --light 1,2,3 --light-dir 0,1,0
2|$s --size 8x8 -o $tmp/x.pfm --light-dir 0,0,0
2|$s --size 8x8 -o $tmp/x.pfm --albedo 1.5
2|$s --size 8x8 -o $tmp/x.pfm --phase-g 0.995
2|$s --size 8x8 -o $tmp/x.pfm --subsamples 8
2|$s --size 8x8 -o $tmp/x.pfm --subsamples 16.5
2|$s --size 8x8 -o $tmp/x.pfm --ambient 0.1,0.1
2|$s --size 8x8 -o $tmp/x.pfm --light-color 1,-1,1
2|$s --size 8x8 -o $tmp/x.pfm --sigma-scale nan
2|$s --size 8x8 -o $tmp/x.pfm --lighting glow
2|$s --size 8x0 -o $tmp/x.pfm
2|$s --size 8x8 -o $tmp/x.pfm --eye 1,2,3 --target 1,2,3
2|$s --size 8x8 -o $tmp/x.pfm --world-units --volume-size 3
2|$s --size 8x8 -o $tmp/x.pfm --bogus 1
2|$s $s --size 8x8 -o $tmp/x.pfm
1|$tmp/none.svo --size 8x8 -o $tmp/x.pfm
1|$tmp/slab.svol --size 8x8 -o $tmp/x.pfm
1|$s --size 8x8 -o $tmp/no/such/dir/x.pfm
EOT
check "lit --help: exit 0" [ "$(code "$acc" lit --help)" = 0 ]

if [ $fails -ne 0 ]; then
    echo "$fails check(s) failed"
    exit 1
fi
echo "all checks passed"
