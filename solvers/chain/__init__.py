"""The flail chain model: handle tip -> N links -> heavy head, as substepped XPBD particles.

Model
-----
``N = link_count`` segments of equal rest length ``L = chain_length / N`` join ``N + 1`` particles.
Particle 0 is the anchor (the handle's tip: kinematic, infinite mass), particles ``1..N-1`` are the
link joints and particle ``N`` is the head's centre, so the head's centre hangs ``chain_length`` from
the handle tip (``chain_length`` therefore includes the head's radius). Each link's mass is lumped half
onto each of its two end particles; the head particle also carries ``head_mass``.

Method, per substep ("small steps": many substeps, one constraint iteration each)
-----------------------------------------------------------------------------
1. Predict ``x += h v`` after exact exponential damping and gravity. With ``joint_damping`` the joints'
   friction first pulls each inner particle's velocity toward its two neighbours' mean (a discrete
   Laplacian of the velocities, explicit, so its gain ``joint_damping · h`` is capped at 1/4 to stay
   stable): it damps bending and leaves a straight chain turning as one untouched. Why: without it the
   light links whip, and where the head lands becomes a chaotic function of the hand's path (moving the
   hand's aim 1 cm moved the head up to 4.8 cm on a blow of the built-in fighter; with 200/s, 1.3 cm).
2. One zero-compliance XPBD iteration of the distance constraints (Macklin, Storey, Lu, Terdiman,
   Chentanez, Jeschke & Müller, "Small Steps in Physics Simulation", SCA 2019). Deviation: the
   iteration is solved *directly* rather than by Gauss-Seidel: for a chain ``J W J^T`` is tridiagonal,
   so all constraints of all characters are one block-diagonal LAPACK ``dptsv`` call (as in Deul,
   Kugelstadt, Weiler & Bender, "Direct Position-Based Solver for Stiff Rods", CGF 2018; the same
   step as the "fast projection" of Goldenthal, Harmon, Fattal, Bercovier & Grinspun, "Efficient
   Simulation of Inextensible Cloth", SIGGRAPH 2007). Why: one red-black Gauss-Seidel sweep leaves a
   residual that is a fixed fraction of each substep's violation, and the exact pass below then
   resolves it without mass weighting: a spurious force that does not vanish as ``h -> 0`` (measured
   on a 12-link chain dropped from horizontal: even at 1000 substeps per frame its head was 0.36 m off
   the converged path within 0.7 s). With the direct step that residual is second order and the
   result converges to the XPBD limit (0.15 um off at the same point).
3. Ground plane and capsule push-out (PBD inequality constraints); Coulomb friction on the ground after
   Macklin, Müller, Chentanez & Kim, "Unified Particle Physics for Real-Time Applications", SIGGRAPH
   2014 (the tangential correction is at most mu times the normal one). Capsules are frictionless.
4. Exact inextensibility in the spirit of follow-the-leader (Müller, Kim & Chentanez, "Fast
   Simulation of Inextensible Hair and Fur", VRIPHYS 2012): each segment keeps its direction and gets
   length ``L``, rebuilt outward from the anchor. Deviation: directions come from the positions before
   the pass, not from the already-moved parent, so the pass is one cumulative sum instead of ``N``
   sequential steps; lengths are exact either way. It is what makes the length guarantee hold at any
   anchor speed (the direct step alone can overshoot when a violent anchor move makes a large error).
5. ``v = (x - x_prev) / h`` (PBD velocity update).

After the capsule push-out the exact pass can pull the head back into a capsule, and compression can
leave joints under the ground; so the exact pass is ground-aware (``kernels.ground_project``:
follow-the-leader with a floor, vectorised as a prefix max), and at every output frame the head is moved
to a free spot within reach (``head.head_target``) and the chain re-posed to reach it with exact lengths
(``head.reach_ik``: Gauss-Newton IK, FABRIK as fallback).

Guarantees at output frames, with the anchor above the ground: every link length exact to rounding; every
particle at least its radius above the ground (joints next to a big head a little higher: they must
reach its centre); the head outside every capsule whenever a free spot is within the chain's reach.
Lengths always win: with no free spot in reach (the anchor deep inside a capsule, or under the ground)
the head or joints are left where the search ended, and ``solvers.quality.chain`` reports the depth.
Link joints are pushed out of capsules each substep but may graze them (only the head is guaranteed).
Between output frames these hold to within one substep's motion.

Internally arrays are particle-major (P, C, 3) so slices along the chain are contiguous for any batch
size; every operation is elementwise or a sequential sum, never a batch-size-dependent reduction, so a
batched run is bit-identical to per-character runs (this matters: the chain is chaotic and amplifies
any rounding difference).

Modules, each importing only the ones above it
----------------------------------------------
``spec``      ChainSpec, Capsules, ChainMotion: what goes in and what comes out;
``kernels``   the batch-independent arithmetic and the XPBD steps on particle-major arrays;
``capsules``  the capsules tracked over a frame, which contacts act, the head's touches of a target;
``head``      the head moved to a free spot at each output frame, and the chain re-posed to reach it;
``simulate``  simulate_chain, the substep loop;
``links``     link_frames, each link's midpoint and rotation for the Blender side.

This package's ``__init__`` imports nothing, so importing the types does not load the kernels.
"""
