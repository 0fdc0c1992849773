; The Sussman anomaly in the classic blocks world: C on A; A and B on the table.
(define (problem sussman) (:domain blocks)
  (:objects a b c - block)
  (:init (on c a) (ontable a) (ontable b) (clear c) (clear b) (handempty))
  (:goal (and (on a b) (on b c))))
