; The Sussman anomaly on the bundled panda_blocks scene:
;   tmkit plan --scene panda_blocks --problem examples/panda_blocks_sussman.pddl -o sussman.tmp
; With a scene, the objects (block_a, block_b, block_c and the table's grid cells) and
; the initial state (block_c on block_a, block_a and block_b on the table) come from the
; scene, so this problem gives only the goal.  An :init here would have to be exactly
; the scene's initial state (it is checked, never dropped).
(define (problem sussman-panda-blocks)
  (:domain tm-blocks)
  (:goal (and (on block_a block_b)
              (on block_b block_c))))
