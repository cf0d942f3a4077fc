"""The closed loop of Fig. 1, compiled: desired signals (:mod:`.signals`), the
environment (:mod:`.environment`), the true plant (:mod:`.plant`), the AFE controller
(7)–(11) (:mod:`.controller`), the comparison observers (:mod:`.observers`), the RK4
stepping (:mod:`.closed_loop`) and where every state and log column sits
(:mod:`.layout`).  The controller never reads the plant's arrays."""
