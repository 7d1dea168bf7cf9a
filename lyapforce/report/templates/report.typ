// lyapforce stability report (PDF, typst).
// Every value comes from sys.inputs as JSON data or as figure bytes: nothing
// user-supplied is ever parsed as typst markup.
#let d = json(bytes(sys.inputs.data))
#let fig(id) = image(bytes(sys.inputs.at("fig_" + id)), format: "svg", width: 100%)
// Header cells of a table, in bold.
#let th(..cells) = cells.pos().map(c => strong(c))
// Typst math written by lyapforce.report.math.to_typst from lyapforce's own LaTeX (the paper's
// print and the derivation), never from user input; user strings are only ever shown as text.
#let m(s) = math.equation(eval(s, mode: "math"))
// A formula of the errata table: typeset when it converted, else its plain-text form.
#let form(t, plain) = if t != "" { m(t) } else { plain }

#set document(title: "Stability report: " + d.name, author: "lyapforce " + d.version)
#set page(
  paper: "a4",
  margin: (x: 1.8cm, y: 2cm),
  header: context {
    if counter(page).get().first() > 1 [
      #set text(8pt, fill: luma(90))
      Stability report: #d.name #h(1fr) lyapforce #d.version
    ]
  },
  footer: context [
    #set text(8pt, fill: luma(90))
    #h(1fr) #counter(page).display("1 / 1", both: true)
  ],
)
#set text(size: 10pt, lang: "en")
#set par(justify: true)
#set heading(numbering: "1.")
#show heading.where(level: 1): it => block(above: 1.4em, below: 0.8em)[#text(13pt, it)]
// Text size in tables (kv measures its cells at this size).
#let table-size = 8.5pt
#show table: set text(table-size)
#show table: set par(justify: false)
#show raw: set text(8pt)
#set table(stroke: (x, y) => (bottom: 0.4pt + luma(190)), inset: (x: 4pt, y: 3pt))

#let sym(s) = {
  emph(s.base)
  if s.sub != "" { sub(s.sub) }
  if s.sup != "" { super(s.sup) }
}
#let eqn(num, body) = grid(
  columns: (1fr, auto),
  align: (center + horizon, right + horizon),
  body, if num == "" [] else [(#num)],
)
// A label/value table. Both columns keep their natural width when the two fit on the line;
// otherwise the label column gets at most 40 % of the line (less when the values need more)
// and the values the rest, so a long label or value wraps in a wide column instead of being
// squeezed to one word a line (an `auto` label column takes as much as it wants).
#let kv-inset = 4pt
#let kv(rows) = layout(size => {
  let labels = rows.map(r => strong(r.label))
  let natural(cells) = cells.fold(0pt, (w, c) => calc.max(w, measure(text(table-size, c)).width))
  let wl = natural(labels) + 2 * kv-inset
  let wv = natural(rows.map(r => r.value)) + 2 * kv-inset
  let label-width = if wl + wv <= size.width { wl } else {
    calc.max(calc.min(wl, 0.4 * size.width), size.width - wv)
  }
  table(
    columns: (label-width, 1fr),
    ..labels.zip(rows.map(r => r.value)).flatten(),
  )
})
#let verdict-box(ok, body) = block(
  width: 100%, inset: 7pt,
  fill: if ok { rgb("#eef7ef") } else { rgb("#fbeeee") },
  stroke: (left: 3pt + if ok { rgb("#1b6e2a") } else { rgb("#a31515") }),
  text(weight: "bold", fill: if ok { rgb("#1b6e2a") } else { rgb("#a31515") }, body),
)

#align(center)[
  #text(17pt, weight: "bold")[Stability report: #d.name]
  #v(0.2em)
  #text(10pt, fill: luma(70), d.description)
  #v(0.2em)
  #text(8.5pt, fill: luma(90))[Problem: #raw(d.source) · generated #d.created by lyapforce #d.version #if d.quick [· *quick mode* (short simulations, tiny campaign, coarse grid)]]
]

= Summary
#verdict-box(d.first_block.ok, d.first_block.headline)
#for l in d.first_block.lines [
  - #l.mark *#l.question*: #l.answer
]
#if d.first_block.model != "" [*model*: #d.first_block.model]

#text(8.5pt, fill: luma(70))[What each answer covers: "What this covers", below.]
== What this covers
#d.verdict
Controller: the parallel force/position law (16) of Chiaverini and Siciliano,
#eqn("16", $ u = -k_D dot(x) + k_P Delta x + g(x) + f_d + k_F Delta f + k_I integral_0^t Delta f dif tau $)
acting on the arm in operational space (2) in contact with a frictionless elastic plane (8):
#eqn("2", $ B(x) dot.double(x) + C(x, dot(x)) dot(x) + g(x) = u - f $)
#eqn("8", $ f = k n n^T (x - x_0) quad "while" n^T (x - x_0) > 0 $)
#table(
  columns: 3,
  ..th([gain], [value], [unit]),
  ..d.design.gains.map(g => (sym(g.symbol), g.value, g.unit)).flatten(),
  emph[ρ], d.design.rho, [1/s],
)
#text(8.5pt, fill: luma(70))[Scope of the verdict: #d.scope]
#for g in d.summary [
  #heading(level: 2, numbering: none, g.title)
  #text(8.5pt, fill: luma(70), g.scope)
  #kv(g.rows)
]
Predicted equilibrium (12)–(13): the force error vanishes, $f_infinity = f_d$, at the expense of a position error along $n$:
#eqn("12", $ x_infinity = n f_(d n) / k + n n^T x_0 + (I - n n^T) x_d $)
#if d.six_dof != none [In 6-D ($x = (p, L phi)$, $n = (n_p, 0)$) the same equilibrium holds for the
position $p$ of the tool frame's origin, with $n_p$ for $n$, and the orientation settles at
$phi_d$: $x_infinity = (p_infinity, L phi_d)$, $f_infinity = (f_(d n) n_p, 0)$ (the proof rebuilt at $m = 6$).]

= Problem
#for group in d.problem [
  *#group.title*
  #kv(group.rows)
]
*Gain limits*
#table(
  columns: 4,
  ..th([gain], [min], [max], [unit]),
  ..d.design.gains.map(g => (sym(g.symbol), g.min, g.max, g.unit)).flatten(),
)

= Plant bounds
The conditions need only two facts about the arm: the largest eigenvalue $lambda_M$ of the
operational-space inertia $B(x)$ (37) and the bound $Phi$ of its derivative along the error (28):
#eqn("37", $ lambda_m I <= B(x) <= lambda_M I $)
#eqn("28", $ norm(sum_(i=1)^3 e_i (partial B) / (partial x_i)) <= Phi $)
#if d.six_dof != none [Here $B(x)$ is the 6×6 inertia of the whole arm and the sum in (28) runs over $i = 1 dots 6$: #d.six_dof. The "where: $x$" column gives $x = (p, L phi)$.]
#table(
  columns: 6,
  ..th([bound], [value], [unit], [where: $x$ (m)], [where: $q$ (rad)], [IK branch]),
  ..d.bounds.rows.map(r => (sym(r.symbol), r.value, r.unit, r.x, r.q, r.branch)).flatten(),
)
#kv((
  (label: "kind", value: d.bounds.kind),
  (label: "source", value: d.bounds.source),
  (label: "robot model", value: d.bounds.robot),
  (label: [smallest $sigma_min (J)$ over the workspace], value: d.bounds.sigma_min_j),
  (label: "workspace samples", value: d.bounds.samples),
  (label: "safety factor", value: d.bounds.safety_factor),
))

= Derived conditions and errata
The closed loop (27) is written in $z = (dot(x), e, s_n)$ with the Lyapunov function
$V = 1/2 z^T P z$ (29), where
#eqn("30", $ P = mat(B, -rho B, 0; -rho B, k_P I + k'_F k n n^T, k_I k n; 0^T, k_I k n^T, rho k_I k) $)
lyapforce re-derives the proof symbolically. With the bounds (28) and (37), $V >= 0$ and
$dot(V) <= 0$ hold when the following conditions hold for some $rho > 0$ (derived forms):
#eqn("41", $ k_D - rho lambda_M - (rho Phi) / 2 > (rho k_D^2) / (4 k_P) $)
#eqn("42", $ rho (1 + k_F) > k_I $)
#eqn("43", $ k_P > rho^2 lambda_M $)
equivalently, $rho$ must lie in the window
#eqn("", $ k_I / (1 + k_F) < rho < min(k_D / (lambda_M + Phi\/2 + k_D^2 \/ (4 k_P)), sqrt(k_P \/ lambda_M)) $)
The bound of $-dot(V)$ in (38) for the $(dot(x), e)$ block:
#eqn("38", $ Q_38 = mat(k_D - rho lambda_M - rho Phi\/2, -rho k_D\/2; -rho k_D\/2, rho k_P) succ 0 $)

*The printed equations against the derivation (#d.derivation.errata errata)*
#table(
  columns: (auto, auto, 1.6fr, 1fr),
  ..th([eq.], [verdict], [printed / derived], [note]),
  ..d.derivation.equations.map(e => (
    [(#e.eq)],
    if e.agrees { e.verdict } else { text(fill: rgb("#a31515"), weight: "bold", e.verdict) },
    [#text(fill: luma(100))[printed:] #form(e.printed_typst, e.printed) \ #text(fill: luma(100))[derived:] #form(e.derived_typst, e.derived)],
    if e.assumption == "" [#e.note] else [#e.note \ #text(fill: luma(100))[assumption: #e.assumption]],
  )).flatten(),
)

= Gains, ρ window and margins
Gains #d.design.origin\; certified: *#d.design.certified*.
#table(
  columns: 6,
  ..th([gain], [value], [unit], [min], [max], [at a limit]),
  ..d.design.gains.map(g => (sym(g.symbol), g.value, g.unit, g.min, g.max, g.active)).flatten(),
)
#kv((
  (label: [$rho$ window (1/s)], value: d.design.rho_interval),
  (label: [$rho$ used by the certificate (1/s)], value: d.design.rho),
))
#table(
  columns: 4,
  ..th([condition], [holds], [slack (lhs − rhs)], [relative slack]),
  ..d.design.conditions.map(c => ([(#c.eq)], c.holds, c.slack, c.relative)).flatten(),
)
#kv(d.design.margins.map(m => (label: m.name, value: m.value)))
*Objective.* #d.design.objective

*Active limits:* #d.design.active_limits. *Solver:* #d.design.solver.

*Digital controller:* #d.design.sampled.

= Certificate
#text(8.5pt, fill: luma(70))[Scope: #d.scope]

$rho$ = #d.certificate.rho 1/s. Each matrix $M$ below is evaluated at the worst-case inertia
and stiffness and its eigenvalues are computed with `numpy.linalg.eigvalsh`; it counts as
positive definite when its diagonal is positive and the smallest eigenvalue of the unit-free
Jacobi-scaled matrix $D^(-1\/2) M D^(-1\/2)$, $D = "diag" M$, is at least #d.certificate.rtol.
Verified: *#d.certificate.verified*.
#if d.six_dof != none [At $m = 6$ each $(dot(x), e)$ block below is the one listed $times.o I_6$ instead of
$times.o I_3$ (12×12, not 6×6): the same eigenvalues, each twice as often. The blocks and conditions are
those of the proof rebuilt at $m = 6$ with $n = (n_p, 0)$.]
// Relative widths, not `auto`: an auto column sized by its longest cell squeezed the
// description to one word a line.
#text(8.5pt)[#table(
  columns: (1.5fr, 2.2fr, 1.8fr, 0.9fr, 0.9fr, 0.8fr),
  ..th([matrix], [what it is], [eigenvalues], [smallest], [smallest, scaled], [pos. def.]),
  ..d.certificate.blocks.map(b => (raw(b.name), b.description, b.eigenvalues, b.min, b.scaled_min, b.positive)).flatten(),
)]
#if d.certificate.sdot.len() > 0 {
  table(
    columns: 2,
    ..th([coefficient of $dot(s)_n^2$ in (36)/(38), $k (rho k'_F - k_I)$], [value (N/(m·s))]),
    ..d.certificate.sdot.map(s => (s.name, s.value)).flatten(),
  )
}
#if d.certificate.failures.len() > 0 [
  #text(fill: rgb("#a31515"), weight: "bold")[Re-check failures:]
  #for f in d.certificate.failures [- #f]
]

= Simulations
#if d.simulations.six_dof [The whole 6-joint arm with the designed gains in $x = (p, L phi)$
(Pinocchio's dynamics), contact force from the unilateral plane (8) at the tool frame's origin. The
paper's law (16) is compared with the full-compensation parallel law (9)+(11), and the arm also
starts in free space (unplanned contact). The campaign runs the whole 6-joint arm too.] else [The arm with the designed gains, contact force from the
unilateral plane (8). The paper's law (16) is compared with the full-compensation parallel law (9)+(11).]

#text(8.5pt, fill: luma(70))[Scope: #d.simulation_scope]

IK branch of every run#if d.simulations.campaign != none [ and of the campaign]: #d.simulations.branch.
#{
  let t = d.simulations.table
  table(
    columns: 1 + t.columns.len(),
    strong[metric],
    ..t.columns.map(col => [*#col.scenario* \ #text(fill: luma(90), col.controller)]),
    ..t.rows.map(r => (if r.unit == "" [#r.name] else [#r.name (#r.unit)], ..r.cells)).flatten(),
  )
}
#for f in d.figures.filter(f => f.id not in ("region", "envelope")) [
  #figure(box(width: 88%, fig(f.id)), caption: f.caption)
]
*Campaign*

#if d.simulations.campaign != none [
  #let k = d.simulations.campaign
  #k.runs runs over sampled uncertainty (#k.sampled); #k.successes succeeded (#k.success_rate) in #k.seconds s. Success: #k.criteria.
  #table(
    columns: 3,
    ..th([worst over the campaign], [value], [unit]),
    ..k.worst.map(m => (m.name, m.value, m.unit)).flatten(),
  )
] else [No campaign was run.]

= Certified region
#if d.region != none [
  #figure(
    box(width: 80%, fig("region")),
    caption: [Gains $(k_P, k_D)$ certified by (41)–(43) for some $rho$, at $k_F$ = #d.region.kf and $k_I$ = #d.region.ki (grid #d.region.points\; blue: the exact stable set of the linearised loop (Routh–Hurwitz, $B = beta I$) whose share section 9 quotes; green: certified at the nominal bounds, dotted line: with $lambda_M$ and $Phi$ both multiplied by $gamma_min$ = #d.region.gamma), with the problem's limits (dashed) and the chosen gains (star: $k_P$ = #d.region.kp, $k_D$ = #d.region.kd).],
  )
] else [The region was not computed.]

= Beyond the paper
#if d.beyond != none [
  #let b = d.beyond
  Conditions (41)–(43) are sufficient, not necessary. These results, computed by lyapforce (not in
  the paper), measure how much they give away and what more can be certified.

  *Exact stability against the certificate.* The linearised loop at the equilibrium (constant $B$,
  no Coriolis term) has, for $B = beta I$, the normal characteristic polynomial
  $beta s^3 + k_D s^2 + (k_P + (1 + k_F) k) s + k_I k$: Routh–Hurwitz gives its exact stable region.
  (41)–(43) certify *#b.share* of it with $Phi$ and #b.share_linear with $Phi = 0$.
  #text(8.5pt, fill: luma(70))[Scope: #b.scopes.exact]
  #kv(b.exact)

  *A less conservative certificate.* A semidefinite program searches a quadratic Lyapunov function
  of the linearised loop, holding at once at every vertex of the isotropic inertia/stiffness box,
  with the largest decay rate $alpha$; every solution is re-checked in numpy. It covers only frozen
  $B = beta I$ (or $B$ aligned with $n$) and frozen $k$: not a $B$ that is not isotropic (the
  robot's own $B(x)$ in general), not $B$ and $k$ varying in time, not the nonlinear loop.
  #text(8.5pt, fill: luma(70))[Scope: #b.scopes.polytopic]
  #kv(b.polytopic)

  *Region of attraction.* $Phi$ bounds the inertia's derivative only for $norm(e) <= e_max$, so the
  theorem holds only there. The largest level set of $V$ (29) inside that ball, worst case over $B$
  and $k$, gives initial conditions guaranteed to converge (the force integral of (16) starting at zero).
  #text(8.5pt, fill: luma(70))[Scope: #b.scopes.roa]
  #kv(b.roa)

  *Digital implementation.* The sampled-data loop (zero-order hold, force integral by forward Euler,
  plant discretised exactly) over the isotropic $(B, k)$ grid; stable while every spectral radius is
  below 1.
  #text(8.5pt, fill: luma(70))[Scope: #b.scopes.sampled]
  #kv(b.sampled)
  #for n in b.notes [- #n]
] else [The analyses beyond the paper were not computed.]

= Envelope
#if d.envelope != none [
  #let e = d.envelope
  Conditions (41)–(43) do not involve the surface stiffness $k$: in continuous time they hold for
  every $k > 0$. A digital loop with a force filter and a delay is stable only up to some
  stiffness, and the force integral of (16) winds up in free space before the impact. The
  envelope says which surfaces these gains can touch and how fast the arm may approach them:
  #verdict-box(true, e.summary)
  #text(8.5pt, fill: luma(70))[Scope: #e.scope]
  #kv(e.numbers)
  #if d.figures.any(f => f.id == "envelope") [
    #figure(box(width: 95%, fig("envelope")), caption: e.caption)
  ]
  *Nonlinear confirmation of the approach-speed limit.*
  #if e.checks.len() > 0 {
    table(
      columns: 6,
      ..th([approach speed (m/s)], [linearised analysis predicts], [peak force (N)], [contact losses], [simulation], [agrees]),
      ..e.checks.map(k => (k.speed, k.predicted, k.peak, k.losses, k.outcome, k.agrees)).flatten(),
    )
  } else [No nonlinear confirmation was run (see the scope above).]
  #for n in e.notes [- #n]
] else [The envelope was not computed (the notes in the next section say why).]

= Versions and reproduction
Reproduce this report with:
#block(fill: luma(245), inset: 6pt, width: 100%, raw(d.command, block: true))
#grid(
  columns: (1fr, 1fr), gutter: 12pt,
  table(columns: 2, ..th([package], [version]), ..d.versions.map(v => (v.name, v.version)).flatten()),
  table(
    columns: 2, ..th([stage], [wall time (s)]),
    ..d.timings.map(t => (t.stage, t.seconds)).flatten(),
    strong[total], d.total_seconds,
  ),
)
#if d.notes.len() > 0 [
  *Notes*
  #for n in d.notes [- #n]
]

#text(8.5pt, fill: luma(80))[S. Chiaverini and B. Siciliano, _On the stability of a force/position control scheme for robot manipulators_, Università degli Studi di Napoli Federico II. Equation numbers refer to that paper.]
