// The trip report's layout. All words and figures come from content.json (backend/report/
// content.py); the figures are SVG files beside it (backend/report/figures.py). Fonts are the
// ones the Typst compiler embeds (Libertinus Serif, DejaVu Sans Mono): no system font, no network.
#let c = json("content.json")
#let paper = sys.inputs.at("paper", default: "a4")

#set document(title: c.title, author: "mrec", date: none)
#set page(
  paper: paper,
  margin: (x: 1.8cm, top: 2cm, bottom: 2cm),
  header: context [
    #set text(size: 8pt)
    #c.title #h(1fr) #c.board
  ],
  footer: context [
    #set text(size: 8pt)
    dump SHA-256 #raw(c.sha256_short) #h(1fr) page #counter(page).display() of #counter(page).final().first()
  ],
)
#set text(font: "Libertinus Serif", size: 9.5pt, lang: "en")
#set par(justify: false)
#set table(stroke: 0.4pt + luma(160), inset: 4pt)
#show heading.where(level: 1): set text(size: 15pt)
#show heading.where(level: 2): set text(size: 11.5pt)

#let kv(rows) = table(
  columns: (auto, 1fr),
  ..rows.map(r => (strong(r.at(0)), r.at(1))).flatten(),
)

= #c.title

#grid(
  columns: (1fr, auto),
  gutter: 12pt,
  [
    *Board:* #c.board \
    *Profile:* #c.profile_name (#c.profile_description) \
    #c.counts
  ],
  box(stroke: 1.5pt, inset: 8pt, text(size: 16pt, weight: "bold")[Verdict: #c.verdict]),
)

#c.verdict_reason.
#for x in c.excursions [ \ Excursion: #x ]

#kv(c.summary_rows)

#figure(image("map.svg", width: 100%, height: 8.5cm, fit: "contain"), caption: [The trip on the map: its GPS track, legs by line style, stops as circles, events numbered as in the event table.])

== Profile thresholds
#kv(c.profile_rows)

== Legs
#if c.legs.len() == 0 [No legs were found.] else {
  table(
    columns: (auto, auto, 1fr, 1fr, auto, auto),
    table.header([*mode*], [*start (trip time)*], [*from*], [*to*], [*duration*], [*distance*]),
    ..c.legs.flatten(),
  )
}


#pagebreak()
== Events
#if c.events.len() == 0 [No events.] else {
  set text(size: 8pt)
  table(
    columns: (auto, auto, auto, auto, 1.1fr, 1fr, 1.6fr),
    table.header([*no.*], [*kind*], [*severity, verdict*], [*trip time*], [*time (UTC, local)*], [*place*], [*figures; review*]),
    ..c.events.map(e => (
      e.n, e.kind, [#e.severity, #e.verdict], e.trip_time,
      [#e.utc #if e.local != "" [\ #e.local]],
      e.place,
      [*#e.label* \ #e.figures \ _#e.reason _ \ #e.review],
    )).flatten(),
  )
}

== The trip's charts
#figure(image("charts.svg", width: 100%), caption: [Ground speed, tilt from upright, pressure altitude and temperature (minute minimum to maximum, grey) over the trip; events marked (triangles: shocks and drops, squares: tilts) at the dotted lines.])

#if c.severe_events.len() > 0 [
  #pagebreak(weak: true)
  = Severe events
]
#for e in c.severe_events [
  #block(breakable: false, above: 14pt)[
    == #e.n: #e.kind, #e.label (#e.severity, #e.verdict)
    #kv((
      ("time", [#e.utc #if e.local != "" [\ #e.local] \ trip time #e.trip_time]),
      ("place", [#e.place (#e.n on the trip map)]),
      ("figures", e.figures),
      ("judgement", e.reason),
      ..e.attitude,
      ("review", e.review),
    ))
    #if e.burst_svg != none [
      #figure(image(e.burst_svg, width: 100%), caption: [#e.n's burst: accelerometer axes and |a| in g against ms from the trigger; dash-dot: the part's range.])
    ] else [
      No burst was recorded for #e.n: its figures come from the 5 Hz records.
    ]
  ]
]

#pagebreak(weak: true)
== Evidence
#kv(c.evidence)

*How to check this report.* #c.check

#if c.settings.len() > 0 [
  == Appendix: detection settings
  #set text(size: 7pt)
  #columns(2, table(
    columns: (1fr, auto),
    stroke: none,
    inset: 1.5pt,
    ..c.settings.map(r => (raw(r.at(0)), r.at(1))).flatten(),
  ))
]

