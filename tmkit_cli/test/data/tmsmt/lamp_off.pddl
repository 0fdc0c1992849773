; a goal file: no :objects, no :init (the scene gives them)
(define (problem lamp-off) (:domain lit-cubes) (:goal (not (lamp))))
