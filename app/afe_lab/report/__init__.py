"""Every plotly figure: the paper's Fig. 6 (:mod:`.paper`), a run's standalone
``report.html`` (:mod:`.run_report`), a lesson's plots (:mod:`.lesson_plots`), Bode plots
(:mod:`.bode`), a sweep's map (:mod:`.sweep_map`), the figures a lesson may name
(:mod:`.figures`), and the one decimation of a trace for plotting (:mod:`.decimate`)."""
