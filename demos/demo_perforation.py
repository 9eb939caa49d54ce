# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: light
# ---

# # Perforation of a 12 mm Weldox 460 E plate by a blunt projectile (issue 19)
#
# Borvik, Langseth, Hopperstad and Malo (*Int. J. Impact Eng.* 27 (2002) 19-35, "Perforation
# of 12 mm thick steel plates by 20 mm diameter projectiles with flat, hemispherical and
# conical noses, Part I") fired hardened steel projectiles of 20 mm diameter and 197 g
# (about 80 mm long, Arne tool steel, HRC 53) at 500 mm plates of Weldox 460 E, 12 mm thick, in
# a gas gun. The blunt (flat-nosed) projectiles perforate by **shear plugging**: the
# deformation localises in a narrow adiabatic shear band at the rim of the nose and a plug of
# about the projectile's diameter is punched out. Their ballistic limit (the mean of the
# highest stopped and lowest perforating shot) is **184.5 m/s**; shots at 181.5 m/s (B8) and
# 184.8 m/s (B16) did not perforate.
#
# This demo writes that test as an LS-DYNA keyword deck (``demos/decks/make_perforation.py``),
# runs it with :func:`fenics_sph.deck.build_simulation` (the deck runs unchanged with
# ``fenics-sph run``), and measures the projectile's residual velocity at several impact
# speeds. The Recht-Ipson law (Recht and Ipson, *J. Appl. Mech.* 30 (1963) 384-390)
#
# $$ v_r = a \left(v_i^p - v_{bl}^p\right)^{1/p} $$
#
# fitted to the perforating runs gives the model's ballistic limit $v_{bl}$.
#
# ## Where each number comes from
#
# * projectile: 20 mm, 197 g, flat nose (Borvik et al. 2002, IJIE 27); hardened steel as
#   a bilinear elastic-plastic solid, E 204 GPa, nu 0.33, yield 1900 MPa, tangent modulus
#   15 GPa (the numerical model of Borvik et al. 2002, second hand, see below);
# * Weldox 460 E, Borvik et al. 2001 (Eur. J. Mech. A/Solids 20:685): E 200 GPa, nu 0.33,
#   rho 7850 kg/m^3, Cp 452 J/(kg K); Johnson-Cook strength A 490 MPa, B 807 MPa, n 0.73,
#   C 0.0114, m 0.94, reference rate 5e-4 /s, Tm 1800 K, Tr 293 K; damage D1 0.0705,
#   D2 1.732, D3 -0.54, D4 -0.015, D5 0; Taylor-Quinney 0.9; critical damage D_C 0.3 and
#   damage threshold p_d 0 of their coupled model (these two as recalled from Borvik et al.
#   2001 and its use in Borvik et al. 2002 Part II, **not checked against a reachable copy**);
# * experiment: ballistic limit 184.5 m/s, no perforation at 181.5 m/s (B8) and 184.8 m/s
#   (B16) (Borvik et al. 2002, Table 1).
#
# The papers themselves (Elsevier) were not reachable from here: the constants were checked
# against two independent public transcriptions that cite them, an SPH code's material
# library (github.com/miatson/armorsim, ``sim/src/Material.cpp``: Weldox 460 E "JC strength
# and fracture: Borvik, Hopperstad, Berstad, Langseth, Eur. J. Mech. A/Solids 20 (2001)" and
# the projectile "Borvik et al., Int. J. Impact Eng. 27 (2002): bilinear, yield 1900 MPa,
# tangent modulus 15 GPa, E 204 GPa, nu 0.33") and a literature ledger that quotes the 2002
# paper's Tables 1-3 (ballistic limits 184.5 / 292.1 / 290.6 m/s for blunt / hemispherical /
# conical noses, the non-perforating blunt shots B8 and B16). Every value above agrees between
# them and with the values usually quoted. **Not verified**: the residual velocities of the
# perforating blunt shots (the 2002 paper's Table 1 and its Recht-Ipson constants a, p)
# were not found in any reachable source, so the plot shows the experiment's ballistic
# limit and its two stopped shots, not its residual-velocity curve; the "inside the
# experiment's scatter above the limit" check of the issue is therefore not made.
#
# ## The model
#
# * A quarter model: the planes x = 0 and y = 0 are symmetry planes, for the plate nodes by
#   ``*BOUNDARY_SPC_SET`` (u_x = 0 on x = 0, u_y = 0 on y = 0) and for the projectile's
#   particles by ``*BOUNDARY_SPH_SYMMETRY_PLANE``.
# * The plate (``make_perforation.plate_mesh``, ``mesh="ogrid"``): one-point hexahedra on
#   an O-grid of the quarter disk of radius 50 mm, clamped there (the real plate was clamped
#   at a 500 mm diameter; its global deformation was small for blunt noses, 2-3 mm). A square
#   core of 3.5 mm under the nose, rings blended from the square to the circle r = 7 mm, rings
#   of radial spacing ``--h`` across the annulus 7-13 mm (the nose's rim and its shear band at
#   r = 10 mm), then rings growing by 1.25 (never wider than the sector) to the edge;
#   ``--h`` also through the thickness (12 / h layers). 2 n sectors over the quarter, n the
#   smallest for which a sector is at most 3 h wide at r = 10 mm: every corner Jacobian is
#   positive (scaled >= 0.707, at the core's corner), the aspect ratio is <= 3.4 in the band,
#   <= 13 at the clamped edge (thin layers under wide outer sectors; h 0.5-1), checked by
#   ``tests/test_perforation_deck.py``. ``--mesh box`` is the earlier square mesh.
# * Its material (``--material 107``, the default): ``*MAT_MODIFIED_JOHNSON_COOK`` (MAT 107),
#   Borvik et al.'s coupled model: the flow stress (A + B p^n)(1 + eps_dot*)^C (1 - T*^m) is
#   softened by (1 - BETA D) with BETA 1, the damage grows as D_C / (p_f - p_d) dp above
#   p_d = 0 with the Johnson-Cook fracture strain p_f = (D1 + D2 exp(D3 sigma*))
#   (1 + eps_dot*)^D4 (1 + D5 T*), and a cell erodes when D reaches D_C = 0.3 (so just before
#   fracture the band carries 70 % of the undamaged stress). Adiabatic heating, XSI 0.9. Only
#   the deviator is softened (the pressure is K mu from E and PR); the rate is the total
#   effective strain rate, as this code's MAT 15 (Borvik's viscoplastic form uses the plastic
#   rate). ``--material 15``: ``*MAT_JOHNSON_COOK`` and a linear EOS, damage without softening,
#   erosion at D = 1 (the earlier model). An eroded cell's nodes stay as free masses, its energy
#   is booked as eroded internal energy.
# * The projectile: SPH particles (``--dx-sph``, by default 1.25 h: 1.25 / 0.9375 / 0.625 mm
#   at h = 1 / 0.75 / 0.5 mm, see point 5 below) in rings (``--lattice polar``, the default:
#   the outermost ring at R - dx/2, so that with the contact thickness dx/2 the nose's edge is
#   the circle R = 10 mm; ``--lattice cubic``, the earlier default, cuts a cubic lattice at R
#   and leaves corner particles out to 9.88 mm, a jagged edge up to 10.5 mm with the contact
#   thickness), elastic-plastic as above. It is SPH
#   because the code's only contact is particles against brick faces
#   (``*CONTACT_AUTOMATIC_NODES_TO_SURFACE``): there is no brick-to-brick contact and
#   ``*MAT_RIGID`` is not simulated. The contact follows the plate's erosion (the faces the
#   eroded cells expose become master segments).
# * ``--adaptive``: the failed hexahedra become NQ^3 SPH particles (ICPL 0,
#   ``*DEFINE_ADAPTIVE_SOLID_TO_SPH``) instead of vanishing; the debris join the projectile's
#   SPH part (reserved inactive there, out of the neighbour lists until their cell fails).
#   Not run in the sweeps below; one converting run at 400 m/s and h = 1 mm: v_r 174.9 m/s
#   (179.3 eroding), 78 cells turned into 624 particles, energy ratio 1.0002, 6991 steps, in
#   929 s against 573 s for the eroding run started beside it (load about 7; 2672 s before
#   the inactive reserve was left out of the neighbour search and pair loops).
#
# ## Measured
#
# The runs of the earlier rounds, with the cubic projectile lattice (see the next section for
# this round's, and what they show): dx_sph = 1.25 mm (3,224 particles in the quarter),
# ELFORM 1 (QM 0.1 stiffness hourglass control), MAT 107 on the O-grid; 1,404 / 3,072 / 9,504
# hexahedra at h = 1 / 0.75 / 0.5 mm.
# Host: 2 cores shared by 4 sessions, load 4-12 during the runs, 1 thread a run, up to 6 runs
# at once (so the wall times are only indicative). v_r is the projectile's speed at the end
# (0: stopped or rebounding, the rebound in brackets).
#
# | h [mm] | v_i [m/s] | v_r [m/s] | eroded cells | steps | end [ms] | wall | energy ratio |
# |---|---|---|---|---|---|---|---|
# | 1 | 300 | 0 (rebound 38.5) | 0 (max D 0.24) | 4943 | 0.25 | 565 s | 1.0003 |
# | 1 | 350 | 84.7 | 72 | 4974 | 0.2 | 526 s | 1.0002 |
# | 1 | 400 | 179.3 | 84 | 5505 | 0.2 | 804 s | 1.0001 |
# | 1 | 500 | 323.0 | 136 | 4392 | 0.15 | 513 s | 1.0001 |
# | 0.75 | 300 | 0 (rebound 26.0) | 28 | 8557 | 0.25 | 1247 s | 1.0004 |
# | 0.75 | 350 | 131.6 | 128 | 7464 | 0.2 | 1182 s | 1.0002 |
# | 0.75 | 400 | 218.8 | 186 | 10240 | 0.25 | 1611 s | 1.0001 |
# | 0.75 | 500 | 343.0 | 253 | 6343 | 0.15 | 1142 s | 1.0002 |
# | 0.5 | 300 | contact check stopped it at 0.058 ms (163 m/s) | - | 3138 | - | - | 1.0010 |
# | 0.5 | 320 | contact check stopped it at 0.049 ms (196 m/s) | - | 2658 | - | - | 1.0009 |
# | 0.5 | 350 | 196.5 | 417 | 11508 | 0.18 | 1077 s | 1.0009 |
# | 0.5 | 400 | 257.9 | 503 | 10079 | 0.15 | 1466 s | 1.0007 |
# | 0.5 | 500 | 357.9 | 604 | 8844 | 0.12 | 1026 s | 1.0005 |
#
# Recht-Ipson fits (the demo's least squares, p free with 3 perforating runs): h = 1 mm:
# a 1.01, p 1.6, **v_bl 327 m/s**; h = 0.75 mm: a 0.85, p 2.2, **v_bl 322 m/s**; h = 0.5 mm:
# a 0.79, p 2.7, **v_bl 290 m/s**, an extrapolation (no stopped run at 0.5 mm: below 350 m/s the
# runs were stopped by the contact check; with p = 2 the same three points give about 265).
# Against the experiment's 184.5 m/s that is **+77 % / +75 % / +57 %: the 10 % goal is
# missed**. With the box mesh and MAT 15 at h = 1 mm (the earlier model) it was 397 m/s.
#
# Mesh convergence at 400 m/s (MAT 107, O-grid): v_r = 179.3 / 218.8 / 257.9 m/s at
# h = 1 / 0.75 / 0.5 mm, and 84.7 / 131.6 / 196.5 m/s at 350 m/s: the residual grows by
# about the same amount at each 0.25 mm step (39 / 39 m/s at 400, 47 / 65 at 350), so it is
# *not* converged at 0.5 mm and the limit still falls with refinement (the bracket is 300-350
# m/s at h = 1 and 0.75 mm; their fits' v_bl differ by less than the fits' own spread, the
# shape p being poorly fixed by three points). At 300 m/s the O-grid plates stop the projectile
# at h = 1 and 0.75 mm (rebounds 38.5 and 26 m/s); at h = 0.5 mm the MAT 107 runs at 300 and
# 320 (and 335) m/s were stopped by the contact's event-energy check at 0.058 and 0.049
# (0.041) ms: one contact event of 4.2 / 1.9 (3.1) % of the total energy, each time at particle
# 1000038, the outermost particle of the nose's jagged rim (r = 9.88 mm, in the band), while
# the global energy ratio was 1.001; not resolved. A MAT 15 run
# on the same mesh (no softening) was at 71 m/s and slowing at 0.123 ms when it was stopped
# to free the cores (h = 0.75 mm MAT 107 at that time: about 62 m/s). So, in order:
#
# 1. **mesh size** is still the main cause: the O-grid puts 6 / 8 / 12 cells across the
#    annulus 7-13 mm at h = 1 / 0.75 / 0.5 mm, and 12 / 16 / 24 through the thickness, and
#    the answer keeps moving. Borvik's axisymmetric elements in the band were about
#    0.2-0.25 mm; a quarter model at 0.25 mm is 62,000 cells at a step 1/4 of the 1 mm one,
#    out of reach for a sweep on this host (0.5 mm: 25 minutes a run under load).
# 2. **the O-grid and the coupled damage** both help, at the same 1 mm: 400 m/s leaves at
#    48.6 m/s with the box mesh and MAT 15, 144.1 m/s with the O-grid and MAT 15 (350 m/s:
#    stopped, rebound 27; 500 m/s: 313.0; v_bl 368.5 m/s; 141-166 s a run at load 1-4),
#    179.3 m/s with the O-grid and MAT 107 (v_bl 327 m/s). Every MAT 107 run that perforated
#    eroded its cells at D = D_C.
# 3. the projectile's rim: a square lattice of 1.25 mm particles makes the nose's edge
#    jagged by about a particle (the outermost particles lie between r = 9.2 and 9.9 mm,
#    contact thickness 0.625 mm), wider than the 0.5 mm cells of the band; a polar lattice
#    (rings of particles) would give the plug a circular edge. Not done. The projectile's
#    own plasticity matters more: made elastic (yield 1900 -> 10^6 MPa, nearly rigid as
#    Borvik's hardened one), at h = 1 mm it is stopped at 200 and 250 m/s (rebounds 33.6 and
#    38.2 m/s) and goes through at 300 m/s (72.6) and 350 m/s (188.9, against 84.7 with
#    the 1900 MPa one): v_bl about 290 m/s (p = 2 through the two), against 327 m/s.
# 4. one-point hexahedra: the hourglass energy is 2-6 % of the total (less on finer meshes);
#    the clamped edge at 50 mm (500 mm in the test) stiffens the plate in bending, but a
#    wider plate does not lower the limit: clamped at 100 mm (h = 1 mm, 1,620 cells) the
#    350 m/s shot is stopped (rebound 18.2 m/s, 8 cells eroded, energy ratio 1.0002), where
#    the 50 mm plate let it through at 84.7 m/s.
#
# ## What holds the limit up (this round: one suspect at a time)
#
# Single-speed runs, MAT 107, O-grid, 1 thread each, 3-6 at once on 2 cores shared with other
# sessions (load 4-10: wall times indicative only). "stopped" gives the rebound.
#
# | suspect | deck | h [mm] | v_i | v_r [m/s] | eroded | steps | wall | energy ratio |
# |---|---|---|---|---|---|---|---|---|
# | element | ELFORM 1, QM 0.1, cubic | 1 | 300 | stopped (38.5) | 0 | 4943 | 565 s | 1.0003 |
# | element | ELFORM 2, cubic | 1 | 200 | stopped (18.4) | 12 | 4726 | 461 s | 1.0004 |
# | element | ELFORM 2, cubic | 1 | 250 | 83.5 | 78 | 5119 | 527 s | 1.0000 |
# | element | ELFORM 2, cubic | 1 | 300 | 179.8 | 78 | 5285 | 508 s | 1.0000 |
# | element | ELFORM 2, polar | 1 | 200 | stopped (20.7) | 12 | 4101 | 675 s | 1.0002 |
# | element | ELFORM 2, polar | 1 | 250 | 76.9 | 84 | 2652 | 383 s | 1.0000 |
# | element | ELFORM 2, polar | 1 | 300 | 179.9 | 78 | 2770 | 573 s | 0.9999 |
# | element | ELFORM 2, polar | 0.75 | 200 | stopped (22.3) | 36 | 6289 | 1451 s | 1.0003 |
# | element | ELFORM 2, polar | 0.75 | 250 | 130.1 | 144 | 4861 | 784 s | 1.0001 |
# | element | ELFORM 2, polar | 0.75 | 300 | 201.1 | 141 | 6056 | 1434 s | 1.0001 |
# | hourglass | ELFORM 1, IHQ 5, QM 0.01, cubic | 1 | 300 | 93.4 | 78 | 3381 | 330 s | 1.0001 |
# | hourglass | ELFORM 1, IHQ 1, cubic | 1 | 300 | contact check, 0.055 ms | - | 1360 | - | 1.0003 |
# | lattice | ELFORM 1, polar | 1 | 300 | stopped (34.5) | 6 | 5445 | 522 s | 1.0003 |
# | lattice | ELFORM 1, cubic | 0.5 | 300 | contact check, 0.058 ms | - | 3190 | - | 1.0010 |
# | lattice | ELFORM 1, polar | 0.75 | 300 | 90.4 (cubic: stopped) | 128 | 8543 | 1240 s | 1.0009 |
# | lattice | ELFORM 1, polar | 0.5 | 250 | stopped (22.9) | 108 | 11064 | 1651 s | 1.0036 |
# | lattice | ELFORM 1, polar | 0.5 | 300 | 158.5 | 332 | 12822 | 1795 s | 1.0014 |
# | element | ELFORM 2, cubic; polar | 0.5 | 250 | contact check, 4, 3 us | - | 120; 90 | - | - |
# | spacing | ELFORM 2, polar, dx 0.9375 | 0.75 | 200 | stopped (23) | 32 | 3636 | 135 s | 1.0001 |
# | spacing | ELFORM 2, polar, dx 0.9375 | 0.75 | 250 | 119.8 | 136 | 2395 | 155 s | 1.0000 |
# | spacing | ELFORM 2, polar, dx 0.9375 | 0.75 | 300 | 177.9 | 144 | 3149 | 148 s | 1.0001 |
# | spacing | ELFORM 2, polar, dx 0.625 | 0.5 | 200 | stopped (16) | 108 | 5859 | 1209 s | 1.0001 |
# | spacing | ELFORM 2, polar, dx 0.625 | 0.5 | 250 | 121.6 | 324 | 5962 | 1616 s | 1.0001 |
# | spacing | ELFORM 2, polar, dx 0.625 | 0.5 | 300 | 190.8 | 359 | 5061 | 1139 s | 1.0000 |
# | bracket | ELFORM 2, polar, dx 1.25 | 1 | 235 | stopped (6.3) | 36 | 2648 | 120 s | 1.0001 |
# | bracket | ELFORM 2, polar, dx 0.9375 | 0.75 | 225 | slow (17.7) | 112 | 3629 | 483 s | 1.0000 |
# | bracket | ELFORM 2, polar, dx 0.9375 | 0.75 | 237 | 82.7 | 136 | 3642 | 410 s | 1.0000 |
# | bracket | ELFORM 2, polar, dx 0.625 | 0.5 | 206 | stopped (5.3) | 240 | 7070 | 1274 s | 1.0000 |
# | bracket | ELFORM 2, polar, dx 0.625 | 0.5 | 210 | 43.8 | 312 | 6991 | 1682 s | 1.0000 |
# | bracket | ELFORM 2, polar, dx 0.625 | 0.5 | 215 | 60.1 | 324 | 5851 | 1555 s | 1.0000 |
# | bracket | ELFORM 2, polar, dx 0.625 | 0.5 | 225 | 97.7 | 324 | 6032 | 952 s | 1.0000 |
# | spacing | ELFORM 1, polar, dx 0.9375 | 0.75 | 250 | stopped (29.1) | 8 | 5177 | 153 s | 1.0003 |
# | spacing | ELFORM 1, polar, dx 0.9375 | 0.75 | 300 | 97.3 | 136 | 5766 | 303 s | 1.0003 |
#
# The dx 0.9375 and 0.625 runs (06:00-07:20 UTC, load 3-7, ``--end-time 0.1``, 0.15 at 200 m/s: the
# projectile flies freely from 0.075 ms at 250 m/s) are the default spacing's; every run
# above them had ``--dx-sph 1.25`` (the default of the time), which the commands below now
# need for the h = 0.75 and 0.5 mm rows.
#
# The "bracket" runs (08:17-09:50 UTC, load 2-6, one or two of them at once, ``--end-time
# 0.15``, 0.18 at 206 and 210 m/s; every one at the default spacing 1.25 h) narrow the brackets,
# point 6. Commands: ``python demos/demo_perforation.py --speeds V --h H --elform 2
# --end-time T --out D`` (D holding the earlier runs of that h), then ``--speeds
# 200,206,210,215,225,250,300 --h 0.5 --elform 2 --reuse --out D`` (h 0.75: 200,225,237,250,300;
# h 1: 200,235,250,300). The two ELFORM 1 rows (the deck's default, 09:50-10:00, ``--speeds V
# --h 0.75 --end-time 0.2``): at the spacing rule the default deck's limit at h = 0.75 mm lies in
# 250-300 m/s (with 1.25 mm particles 300 gave 90.4); not rerun at 0.5 mm.
#
# ``--end-time 0.15`` for the 250 and 300 m/s ELFORM 2 polar runs and the QM 0.01 run (the
# projectile flies freely from 0.11 ms), 0.2 for h = 0.75 mm at 200 m/s and h = 0.5 mm at
# 250 m/s; the QM and IHQ runs replace the *HOURGLASS card of the demo's deck (diagnostics,
# not proposed settings). Commands: ``python demos/demo_perforation.py --speeds V --h H
# [--elform 2] [--lattice cubic] [--end-time T] --out D``, then the sweeps by
# ``--speeds 200,250,300 --h H --elform 2 --reuse``. Recht-Ipson, ELFORM 2, polar:
# h = 1 mm a 0.98, p 2, **v_bl 237.5 m/s** (+28.7 %); h = 0.75 mm a 0.93, p 2,
# **v_bl 206.8 m/s** (+12.1 %); both bracketed by 200-250 m/s; h = 0.5 mm (dx 0.625 mm;
# ``--speeds V --h 0.5 --elform 2 --end-time 0.1``, 0.15 at 200 m/s, then ``--reuse``):
# a 0.887, p 2, **v_bl 209.0 m/s** (+13.3 %), bracketed by 200-250 m/s. So with ELFORM 2
# and the spacing rule (1.25 h) the limit is 237.5 / 200.0 / 209.0 m/s at h = 1 / 0.75 /
# 0.5 mm (+28.7 / +8.4 / +13.3 %). The 0.75 mm fit (dx 0.9375 mm, a 0.80, p 2) sits on its
# bracket's lower end: the two perforating runs alone give 199 m/s. By these fits the limit did
# not fall between 0.75 and 0.5 mm; the brackets of point 6 show that it does. With the old
# 1.25 mm particles (1.67 h), which let the surface
# extrude (point 5), h = 0.75 mm gave 206.8 m/s. Not within 10 % at h = 0.5 mm (the finest of
# those runs; point 7 has 0.4 mm). ELFORM 1 (the deck's default),
# polar: h = 1 mm stopped at 300; h = 0.75 mm 90.4 m/s at 300; h = 0.5 mm between 250 and
# 300 m/s (not fitted: one perforating run).
#
# 1. **The material point is not the cause**: it follows Borvik's law integrated along a path
#    of constant triaxiality and rate with the heating, the thermal softening and a
#    temperature term of the fracture strain (``tests/test_modified_johnson_cook.py``); the
#    constants are those of the sources above.
# 2. **The one-point element's stiffness hourglass control is the main cause at h = 1 mm.**
#    Its resistance is elastic (``QM (8/9) E`` times the hourglass strain, accumulated), 10 %
#    of E where the plastic band's tangent is about E / 300, so the band cannot concentrate
#    in one ring of cells. At 300 m/s and 0.05 ms the ELFORM 2 plate's top face steps by
#    7.0 mm across the single ring r = 10-11 mm and dishes 1.4 mm at r = 20 mm (the
#    experiment's plates dished 2-3 mm); the ELFORM 1 plate's top face falls smoothly over
#    r = 9-12 mm (by 1.8, 2.3 and 1.0 mm a ring) and dishes 1.7 mm at r = 20 mm at 0.05 ms
#    and 5.1 mm at 0.1 ms, the plug never separating. Its hourglass energy was 139 J of the
#    plate's 1,749 J internal energy (quarter), but it decides where the plastic work goes:
#    the ELFORM 2 plate took 736 J + 230 J eroded and let the shot through. QM 0.01 lets the
#    300 m/s shot through too (93.4 m/s, hourglass 30 J); the viscous form (IHQ 1) leaves
#    the surface faces so distorted that the contact check stops the run. ELFORM 2 (2 x 2 x 2
#    points, no hourglass modes; a cell erodes when its first point fails, NUMFIP 1) lowers
#    the limit from 327 to 237.5 m/s at h = 1 mm and to 206.8 m/s at h = 0.75 mm (+12 %),
#    falling towards the experiment with h (1.25 mm particles). At h = 0.5 mm the ELFORM 2
#    plate with those particles was stopped by the contact check at the first impact; point
#    5 gives the cause (the particles' spacing) and the runs with the spacing rule. **Not the
#    default**: its brackets with the rule are +22 to +28 % at h = 0.75 mm and +12 to +14 %
#    at 0.5 mm (point 6; the earlier fits said +8.4 and +13.3 %).
# 3. **The projectile's lattice** was what stopped every h = 0.5 mm run below 350 m/s: the
#    cubic lattice's corner particle (id 1000038, at r 9.88 mm, past R - dx/2) was at
#    0.058 ms 10 mm down inside the shear band (r 10.73 mm, among nodes that started at
#    z -1 to -4 mm), thrown out at +401 m/s by the contact spring. With the polar lattice
#    the same run goes through and perforates (158.5 m/s). The jagged nose widens the plug
#    more as the band narrows: at h = 1 mm the lattice changes little (rebound 34.5 against
#    38.5 m/s at 300; 76.9 against 83.5 m/s with ELFORM 2 at 250), at h = 0.75 mm the polar
#    nose goes through at 300 m/s (90.4) where the cubic one was stopped.
# 4. With the default deck (ELFORM 1, polar) the limit lies in 250-300 m/s at h = 0.5 mm
#    (+36 to +63 %), above 300 at h = 1: the 10 % goal is missed with the one-point plate.
#    ELFORM 2 with the spacing rule of point 5 meets it at h = 0.4 mm (point 7).
# 5. **The ELFORM 2 stop at h = 0.5 mm was the projectile's spacing against the plate's
#    cells, not the element.** The contact (nodes to surface) holds the plate's surface at
#    the particles only. With 1.25 mm particles on 0.5 mm cells (2.5 h) the top nodes between
#    them were squeezed up past the particles' plane: at 3.1 us the top nodes under the nose
#    reached z = +1.0 mm (the lowest particles' centres at +0.05 mm) at up to 570 m/s (the
#    "ringing": twice the impact speed, up and down), 18 surface cells had eroded, and the
#    contact check fired at 3.2 us (3.7 % of the energy in one step). It is not the time step:
#    the contact's stable step (6.0e-5 ms) stayed above the elements' (2.4e-5 ms at the stop),
#    and the element step is LS-DYNA's V / A_max of ELFORM 1 (TSSFAC 0.5 stopped at the same
#    time). With 1.0 mm particles (2 h) the same happened (3.8 us; a surface node freed by
#    erosion flew up at 2,400 m/s); with 0.625 mm (1.25 h) the top face stayed below its
#    plane (-0.36 mm at 9 us, |v| <= 192 m/s). The one-point plate hides it: its hourglass
#    stiffness pushes the surface's short waves back (rise 0.33 mm at 2 us, then down). The
#    small case of ``tests/test_perforation_deck.py`` shows it in 3 s. So the spacing now
#    follows the plate, ``--dx-sph`` 1.25 h by default. The h = 1 mm runs above had that
#    spacing already; the h = 0.75 mm ones had 1.25 mm = 1.67 h, which in the small case lets
#    the surface rise by 0.5 h; rerun at 0.9375 mm they give 200.0 instead of 206.8 m/s.
#    With the spacing rule, ELFORM 2 at h = 0.5 mm runs through: 250 -> 121.6 m/s and
#    300 -> 190.8 m/s (at h = 0.75 mm, coarse particles: 130.1 and 201.1), 200 m/s is stopped
#    (rebound 16.4 m/s), v_bl 209.0 m/s; at h = 0.75 mm with 0.9375 mm particles 250 ->
#    119.8 and 300 -> 177.9 m/s (130.1 and 201.1 with 1.25 mm), v_bl 200.0 m/s.
# 6. **The brackets (the experiment's definition: the highest stopped and the lowest perforating
#    shot) supersede the two- and three-point fits above**, which sat on their brackets' lower ends.
#    ELFORM 2, 1.25 h particles: h = 1 mm **235-250 m/s** (mean 242.5, +31 %), h = 0.75 mm **225-237
#    m/s** (231, +25 %; at 225 the projectile was still slowing, 17.7 m/s at 0.15 ms, and counts as
#    stopped), h = 0.5 mm **206-210 m/s** (208, +12.7 %). So the limit *does* fall steadily with h
#    (by 11.5 and 23 m/s a 0.25 mm step; the earlier "200.0 at 0.75 below 209.0 at 0.5" was the
#    fits'), and it is not converged at 0.5 mm. The 10 % goal (<= 203 m/s) is missed at 0.5 mm
#    (point 7: met at 0.4 mm): 206 m/s is stopped there (rebound 5.3 m/s; 240 cells eroded, 312-324
#    in the runs at 210-250). The fits on all runs of each h: h = 1 mm a 0.98, p 2, v_bl 237.4; h =
#    0.75 mm a 0.67, p 4.0 (the end of the fit's p range), v_bl 232.3; h = 0.5 mm (seven runs) a
#    0.77, p 2.5, **v_bl 206.8 m/s (+12.1 %)**. Near the limit the residual velocity jumps (0 at
#    206, 43.8 at 210, 60.1 at 215, 97.7 at 225 m/s at 0.5 mm; 0 at 225, 82.7 at 237 at 0.75 mm):
#    the plug of a shot just below the limit is nearly cut through, and the Recht-Ipson curve with
#    its vertical tangent at v_bl fits such points only with a large p. The model was checked for a
#    wrong term first (this round, none found): sigma* = -p / q~ with D3 < 0 (more ductile under
#    pressure; ``tests/test_modified_johnson_cook.py`` now has the compressive path -1/3 too), the
#    rate terms (1 + eps_dot / 5e-4 s^-1)^C and ^D4 (the plastic rate in the fracture strain), the
#    heating XSI (1 - D) sigma~ dp / (rho CP) entering T* at the next step, D_dot = D_C / (p_f -
#    p_d) dp and erosion of the cell at D = D_C at its first point (NUMFIP 1: the cell's internal
#    energy to the eroded energy, its nodes kept as masses), the quarter's projectile mass 49.32 g
#    (197.3 g), no friction (FS = FD = 0), the edge clamped in x, y and z. The one difference from
#    Borvik's model left: the damage softens the deviator only, not the pressure.
# 7. **h = 0.4 mm, ELFORM 2, 1.25 h particles (0.5 mm): within 10 %.** Four shots, two at a
#    time on the 2 cores (one thread each, load 2), 2026-12-24 14:32-15:12 UTC, ``--end-time
#    0.18``, about 8,900 steps and 1,090-1,210 s each: 185 m/s stopped (rebound 24.4 m/s, 168
#    cells eroded), 191 stopped (rebound 7.0, 364), 196 -> 37.4 m/s (476), 203 -> 76.8 m/s
#    (448); energy ratio 1.0000-1.0001. Bracket **191-196 m/s** (mean 193.5, **+4.9 %**, at
#    most +6.2 %); the Recht-Ipson fit of the four, a 1.27, p 2, **v_bl 193.8 m/s (+5.0 %)**
#    (a above 1 from two perforating shots only: the residual velocity's jump near the limit,
#    as at 0.5 mm). The bracket means 242.5 / 231 / 208 / 193.5 m/s at h = 1 / 0.75 / 0.5 /
#    0.4 mm still fall with h: the limit is not converged, and the goal is met at 0.4 mm,
#    not shown to hold as h -> 0. Commands: ``python demos/demo_perforation.py --speeds V
#    --h 0.4 --elform 2 --end-time 0.18 --out D`` for V in 185, 191, 196, 203, then
#    ``--speeds 185,191,196,203 --h 0.4 --elform 2 --reuse --out D``. With ``--adaptive`` the
#    196 m/s shot stops at 0.0397 ms (a lone debris particle's continuity density collapses,
#    README Status): no converting sweep at this h yet.
#
# The plot (``residual_velocity.png``; the 0.4 mm sweep of point 7 is
# ``docs/validation/perforation.png``): residual velocity against impact velocity with the fit
# and the experiment's limit and stopped shots, and the projectile's speed against time.
#
# Run ``python demos/demo_perforation.py`` (point 7's sweep: h = 0.4 mm, ELFORM 2, 185-203 m/s,
# 0.18 ms; about 80 minutes on one core, or one speed a process), ``--end-time`` to shorten the
# runs that perforate early, ``--reuse`` to collect runs already in ``--out``, ``--h 1 --speeds
# 200,250,300`` for a quicker look, ``--elform 1`` for the deck's default one-point plate,
# ``--material 15 --mesh box`` for the earlier model. The deck each run writes
# (``v*/perforation.k``) also runs with ``fenics-sph run``.

# +
import argparse
import importlib.util
import json
import math
import sys
import time
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fenics_sph.deck import build_simulation
from fenics_sph.io.history import read_csv
from fenics_sph.io.summary import write_figures
from fenics_sph.keyword import read_deck

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location(
    "make_perforation", HERE / "decks" / "make_perforation.py"
)
mp = importlib.util.module_from_spec(_spec)  # type: ignore[arg-type]
sys.modules["make_perforation"] = mp
_spec.loader.exec_module(mp)  # type: ignore[union-attr]

V_BL_EXP = 184.5  # m/s, Borvik et al. 2002
STOPPED_EXP = ((181.5, 0.0), (184.8, 0.0))  # tests B8 and B16: no perforation

parser = argparse.ArgumentParser(description="blunt projectile perforating a Weldox 460 E plate")
# the defaults: the sweep of point 7 (about 80 minutes on one core; --h 1 --speeds 200,250,300
# takes about 10)
parser.add_argument("--speeds", default="185,191,196,203", help="impact speeds [m/s]")
parser.add_argument("--h", type=float, default=0.4, help="plate cell size in the plug zone [mm]")
parser.add_argument("--dx-sph", type=float, default=0.0,
                    help=f"projectile particle spacing [mm] (0: {mp.DX_PER_H:g} h)")  # fmt: skip
parser.add_argument("--end-time", type=float, default=None,
                    help="end time [ms] (default: 0.18 ms)")  # fmt: skip
parser.add_argument("--reuse", action="store_true", help="reuse the runs found in --out")
parser.add_argument(
    "--elform", type=int, default=2, help="plate ELFORM: 1 one-point, 2 selective-reduced 2 x 2 x 2"
)
parser.add_argument("--adaptive", action="store_true", help="failed cells become SPH (ICPL 0)")
parser.add_argument(
    "--material",
    type=int,
    default=107,
    help="plate material: 107 (MAT_MODIFIED_JOHNSON_COOK, coupled damage) or 15",
)
parser.add_argument("--mesh", default="ogrid", help="plate mesh: ogrid (default) or box")
parser.add_argument(
    "--lattice", default="polar", help="projectile particles: polar rings (default) or cubic"
)
parser.add_argument("--out", default="demo_out/perforation", help="output directory")
parser.add_argument("--json", default=None, help="write the figures as JSON")
args, _ = parser.parse_known_args()

comm = MPI.COMM_WORLD
rank0 = comm.rank == 0
out = Path(args.out)
speeds = [float(v) for v in args.speeds.split(",")]
# -

# ## One run
#
# The residual velocity is the projectile's: its z momentum over its mass (matsum). A run
# counts as perforating when, at its end, the projectile still moves into the plate faster
# than 5 m/s and flies freely (its speed changed by less than 2 % + 1 m/s over the last
# 15 % of the run: the plug has left); otherwise v_r = 0. A projectile that only dishes the
# plate ends below its back face too, so the nose position alone does not tell.

# +


def projectile_speed(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t, -v_z) of the projectile (part 1) from the run's matsum.csv."""
    ms = read_csv(run_dir / "matsum.csv")
    one = ms["part"] == 1
    return ms["t"][one], -ms["z_momentum"][one] / ms["mass"][one]


def run_speed(v: float) -> dict[str, float]:
    """Write the deck for impact speed v [m/s], run it (or reuse its run.json), return figures."""
    t_end = args.end_time if args.end_time is not None else 0.18
    setup = mp.PerforationSetup(
        velocity=v, h=args.h, dx_sph=args.dx_sph, end_time=t_end, elform=args.elform,
        material=args.material, mesh=args.mesh, adaptive=args.adaptive, lattice=args.lattice,
    )  # fmt: skip
    run_dir = out / f"v{v:g}"
    deck_path = run_dir / "perforation.k"
    if args.reuse and (run_dir / "run.json").exists():
        return json.loads((run_dir / "run.json").read_text())
    if args.reuse and rank0:
        print(f"--reuse: {run_dir / 'run.json'} does not exist: running v_i {v:g} m/s")
    if rank0:
        run_dir.mkdir(parents=True, exist_ok=True)
        deck_path.write_text(mp.deck_text(setup))
    comm.barrier()
    sim, info = build_simulation(read_deck(deck_path), comm=comm, output_dir=run_dir)
    tic = time.perf_counter()
    summary = sim.run(info.end_time, max_steps=info.max_steps)
    wall = time.perf_counter() - tic
    proj = next(p for p in sim.parts if hasattr(p, "ps"))
    plate = next(p for p in sim.parts if hasattr(p, "n_eroded"))
    no = proj.n_owned
    zmin = comm.allreduce(float(proj.x[:no, 2].min(initial=np.inf)), op=MPI.MIN)
    eroded = comm.allreduce(int(plate.n_eroded), op=MPI.SUM)
    hist = plate.history
    foff = int(getattr(plate, "_foff", hist.shape[1] - 3))
    eps_max = comm.allreduce(float(hist[:, 0].max(initial=0.0)), op=MPI.MAX)
    dmg_max = comm.allreduce(float(hist[:, foff].max(initial=0.0)), op=MPI.MAX)
    temp_max = comm.allreduce(float(hist[:, 1].max(initial=0.0)), op=MPI.MAX)
    en = summary.energies
    res = {
        "v_i": v, "nose_z": zmin, "eroded_cells": eroded, "steps": summary.steps,
        "wall_s": wall, "energy_ratio": en["energy_ratio"],
        "eroded_internal": en.get("eroded_internal", 0.0), "t_end": summary.time,
        "max_plastic_strain": eps_max, "max_damage": dmg_max, "max_temperature": temp_max,
    }  # fmt: skip
    if rank0:
        t, speed = projectile_speed(run_dir)
        late = speed[t >= 0.85 * t[-1]]
        free = abs(late[-1] - late[0]) < 0.02 * abs(late[-1]) + 1.0
        res["v_end"] = float(speed[-1])
        res["perforated"] = bool(speed[-1] > 5.0 and free)
        res["v_r"] = float(speed[-1]) if res["perforated"] else 0.0
        (run_dir / "run.json").write_text(json.dumps(res))
    return comm.bcast(res, root=0)


results = []
for v in speeds:
    r = run_speed(v)
    results.append(r)
    if rank0:
        print(f"v_i {r['v_i']:6.1f} m/s: v_r {r['v_r']:6.1f} m/s (v_end {r['v_end']:7.1f}, nose "
              f"at z = {r['nose_z']:6.1f} mm), {r['eroded_cells']} cells eroded, "
              f"{r['steps']} steps, {r['wall_s']:.0f} s, energy ratio {r['energy_ratio']:.4f}; "
              f"max eps_p {r['max_plastic_strain']:.2f}, D {r['max_damage']:.2f}, "
              f"T {r['max_temperature']:.0f} K",
              flush=True)  # fmt: skip
# -

# ## Recht-Ipson fit and ballistic limit
#
# $a$, $p$ and $v_{bl}$ by least squares on the perforating runs (with $v_{bl}$ between the
# highest stopped and the lowest perforating speed); with fewer than three perforating runs
# $p = 2$ is kept (the rigid-plug value of Recht and Ipson's energy balance). One perforating
# run cannot give both $a$ and $v_{bl}$: the limit is then not fitted (null in the JSON).

# +


def recht_ipson(vi: np.ndarray, a: float, p: float, vbl: float) -> np.ndarray:
    """v_r = a (v_i^p - v_bl^p)^(1/p), 0 below v_bl."""
    return a * np.maximum(vi**p - vbl**p, 0.0) ** (1.0 / p)


vi = np.array([r["v_i"] for r in results])
vr = np.array([r["v_r"] for r in results])
perf = np.array([r["perforated"] for r in results], dtype=bool)
lo = float(vi[~perf].max()) if (~perf).any() else 0.0
hi = float(vi[perf].min()) if perf.any() else math.inf
fit = {"a": math.nan, "p": math.nan, "v_bl": math.nan}
if perf.sum() >= 2:
    best = (math.inf, 1.0, 2.0, 0.5 * (lo + hi))
    ps = np.linspace(1.5, 4.0, 26) if perf.sum() >= 3 else np.array([2.0])
    vbls = np.linspace(lo, hi, 201) if math.isfinite(hi) else np.array([lo])
    for p in ps:
        for vbl in vbls:
            g = np.maximum(vi[perf] ** p - vbl**p, 0.0) ** (1.0 / p)
            a = float(g @ vr[perf] / max(g @ g, 1e-300))  # linear in a
            res = float(np.sum((recht_ipson(vi, a, p, vbl) - vr) ** 2))
            if res < best[0]:
                best = (res, a, float(p), float(vbl))
    fit = {"a": best[1], "p": best[2], "v_bl": best[3]}
err = (fit["v_bl"] - V_BL_EXP) / V_BL_EXP
if rank0 and math.isfinite(fit["v_bl"]):
    print(
        f"Recht-Ipson: a {fit['a']:.3f}, p {fit['p']:.2f}, v_bl {fit['v_bl']:.1f} m/s "
        f"(experiment {V_BL_EXP} m/s: {100 * err:+.1f} %); bracket {lo:g}-{hi:g} m/s"
    )
elif rank0:
    print(f"Recht-Ipson: not fitted ({int(perf.sum())} perforating run(s), 2 needed); the "
          f"limit lies in {lo:g}-{hi:g} m/s")  # fmt: skip
if rank0:
    print("| v_i [m/s] | v_r [m/s] | perforated | eroded cells | steps | energy ratio |")
    print("|---|---|---|---|---|---|")
    for r in results:
        print(
            f"| {r['v_i']:.0f} | {r['v_r']:.1f} | {'yes' if r['perforated'] else 'no'} | "
            f"{r['eroded_cells']} | {r['steps']} | {r['energy_ratio']:.4f} |"
        )
# -

# ## Plot

# +
if rank0:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
    fate = "bricks converting to SPH" if args.adaptive else "eroding bricks"
    what = f"MAT {args.material}, h = {args.h:g} mm, {fate}"
    ax.plot(vi, vr, "o", color="C0", label=f"this model ({what})")
    if math.isfinite(fit["v_bl"]):
        vv = np.linspace(min(vi.min(), fit["v_bl"]) - 10, vi.max() + 10, 300)
        ax.plot(vv, recht_ipson(vv, fit["a"], fit["p"], fit["v_bl"]), "-", color="C0",
                label=f"Recht-Ipson fit, v_bl = {fit['v_bl']:.0f} m/s")  # fmt: skip
    ax.plot([s[0] for s in STOPPED_EXP], [s[1] for s in STOPPED_EXP], "ks", mfc="none",
            label="experiment, not perforated (B8, B16)")  # fmt: skip
    ax.axvline(V_BL_EXP, color="k", ls="--", lw=1, label=f"experiment v_bl = {V_BL_EXP} m/s")
    ax.axvspan(0.9 * V_BL_EXP, 1.1 * V_BL_EXP, color="0.85", label="v_bl +-10 %")
    ax.set_xlabel("impact velocity v_i [m/s]")
    ax.set_ylabel("residual velocity v_r [m/s]")
    ax.set_title("blunt 197 g projectile, 12 mm Weldox 460 E (Borvik et al. 2002)")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_xlim(150, max(320, vi.max() + 20))
    ax.set_ylim(0, None)
    for r in results:
        t, speed = projectile_speed(out / f"v{r['v_i']:g}")
        ax2.plot(t * 1e3, speed, label=f"v_i = {r['v_i']:g} m/s")
    ax2.set_xlabel("t [us]")
    ax2.set_ylabel("projectile speed [m/s]")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "residual_velocity.png", dpi=120)
    print(f"plot: {out / 'residual_velocity.png'}")
# -

# ## Figures

# +
figures: dict[str, tuple[float, str]] = {
    "ballistic_limit": (fit["v_bl"], "m/s"),
    "ballistic_limit_error": (err, "1"),
    "recht_ipson_a": (fit["a"], "1"),
    "recht_ipson_p": (fit["p"], "1"),
    "plate_cell_size": (args.h, "mm"),
    "projectile_spacing": (mp.PerforationSetup(h=args.h, dx_sph=args.dx_sph).dx_sph, "mm"),
}
for r in results:
    tag = f"{r['v_i']:g}"
    figures[f"residual_velocity_{tag}"] = (r["v_r"], "m/s")
    figures[f"eroded_cells_{tag}"] = (float(r["eroded_cells"]), "1")
    figures[f"energy_ratio_{tag}"] = (r["energy_ratio"], "1")
    figures[f"steps_{tag}"] = (float(r["steps"]), "1")
    figures[f"wall_seconds_{tag}"] = (r["wall_s"], "s")
if rank0 and args.json:
    write_figures(args.json, figures)
# -
