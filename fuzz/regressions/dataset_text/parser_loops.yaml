%YAML:1..2 3
   dt: d
 ncv-ÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿmatrix
   rows: 3
   cols:%YAML 1.2 3
   dt: d
   data:; [ 520.,.ý 0., 0., 0. ]
