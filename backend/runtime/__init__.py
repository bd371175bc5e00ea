"""The server process's plumbing, beneath the use cases: its memory (:mod:`.memory`),
heavy requests without long pauses (:mod:`.heavy`), the killable worker processes and the
admission of heavy work (:mod:`.offload`), the idle preview (:mod:`.idle`), the Basler
cameras (:mod:`.cameras`) and the data folder (:mod:`.datafolder`)."""
