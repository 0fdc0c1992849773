; Blocks world on grid locations, after TMKit's tm-blocks domain.
; Blocks stand on named locations (cells of a grid on each surface) or on each other.
(define (domain tm-blocks)
  (:requirements :strips :typing :negative-preconditions :disjunctive-preconditions :equality)
  (:types block location)
  (:predicates
    (on ?x - block ?y - block)        ; x stands on y
    (ontable ?x - block ?l - location) ; x stands on location l
    (clear ?x)                         ; nothing on block or location x
    (handempty)
    (holding ?x - block))

  (:action pick-up
    :parameters (?x - block ?l - location)
    :precondition (and (clear ?x) (ontable ?x ?l) (handempty))
    :effect (and (holding ?x) (clear ?l)
                 (not (ontable ?x ?l)) (not (clear ?x)) (not (handempty))))

  (:action put-down
    :parameters (?x - block ?l - location)
    :precondition (and (holding ?x) (clear ?l))
    :effect (and (ontable ?x ?l) (clear ?x) (handempty)
                 (not (holding ?x)) (not (clear ?l))))

  (:action stack
    :parameters (?x - block ?y - block)
    :precondition (and (holding ?x) (clear ?y) (not (= ?x ?y)))
    :effect (and (on ?x ?y) (clear ?x) (handempty)
                 (not (holding ?x)) (not (clear ?y))))

  (:action unstack
    :parameters (?x - block ?y - block)
    :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (clear ?y)
                 (not (on ?x ?y)) (not (clear ?x)) (not (handempty)))))
