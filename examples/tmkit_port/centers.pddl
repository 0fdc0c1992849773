; Pick-and-place onto the centre of a support: a surface (room for one more object at
; its centre) or the top of another object.
(define (domain centers)
  (:requirements :typing :negative-preconditions :disjunctive-preconditions :equality)
  (:types thing - object)
  (:predicates (on ?x - thing ?y - thing) (clear ?x - thing) (holding ?x - thing) (handempty)
               (moveable ?x - thing) (surface ?x - thing) (centre-free ?x - thing))
  (:action pick
    :parameters (?x - thing ?from - thing)
    :precondition (and (moveable ?x) (on ?x ?from) (clear ?x) (handempty))
    :effect (and (holding ?x) (clear ?from) (not (on ?x ?from)) (not (handempty))))
  (:action place
    :parameters (?x - thing ?to - thing)
    :precondition (and (holding ?x) (not (= ?x ?to))
                       (or (and (surface ?to) (centre-free ?to)) (and (not (surface ?to)) (clear ?to))))
    :effect (and (on ?x ?to) (handempty) (not (holding ?x)) (not (clear ?to)) (not (centre-free ?to)))))
