
 ---g0.ÅßË
:ro
 -plumb_bob--g0.+