"""Every plotly figure: the paper's panels and the standalone HTML report
(:mod:`.paper`), a lesson's plots (:mod:`.lesson_plots`), Bode plots (:mod:`.bode`),
a sweep's map (:mod:`.sweep_map`), and the figures a lesson may name (:mod:`.figures`)."""
