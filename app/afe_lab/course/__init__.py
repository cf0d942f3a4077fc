"""The lessons as a course: the lesson format (:mod:`.lesson`) and its validation
(:mod:`.validation`), the texts' Markdown and MathML (:mod:`.markdown`), finding and
loading lessons and judging a run against their tasks (:mod:`.catalog`), and a lesson's
report figures (:mod:`.figures`)."""
