"""What a run shows: standard metrics (:mod:`.metrics`), machine checks (:mod:`.checks`),
the gain condition (12) (:mod:`.condition`), step-response bandwidths measured
(:mod:`.measure`) and predicted (:mod:`.linear`), the named metrics lessons ask for —
bandwidths (:mod:`.bandwidth_metrics`) and the rest (:mod:`.run_metrics`), in the one
explicit table of :mod:`.registry` — and ``summary.json`` (:mod:`.summary`)."""
