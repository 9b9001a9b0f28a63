<scene version="3.0.0">
    <!-- The material-preview scene with an `blinnphong` sphere; its parameters are
         scene defaults (-D name=value). -->
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <default name="integrator" value="path"/>
    <default name="max_depth" value="6"/>
    <default name="kd" value="0.1, 0.3, 0.12"/><default name="ks" value="0.4"/><default name="exponent" value="200"/><default name="normalization" value="energy"/><default name="viewer" value="local"/>
    <default name="env" value="0.05"/>

    <integrator type="$integrator">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="30"/>
        <transform name="to_world">
            <lookat origin="0, 1.6, 5.5" target="0, 0.55, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="blinnphong" id="material"><rgb name="diffuse_reflectance" value="$kd"/><float name="specular_reflectance" value="$ks"/><float name="exponent" value="$exponent"/><string name="normalization" value="$normalization"/><string name="viewer" value="$viewer"/><vector name="view_direction" x="0" y="0.2" z="1"/></bsdf>

    <shape type="sphere">
        <point name="center" x="0" y="1" z="0"/>
        <float name="radius" value="1"/>
        <ref id="material"/>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="6"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.45, 0.45, 0.42"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="3" y="5" z="3"/>
        <float name="radius" value="0.5"/>
        <emitter type="area">
            <rgb name="radiance" value="30"/>
        </emitter>
    </shape>

    <emitter type="constant">
        <rgb name="radiance" value="$env"/>
    </emitter>
</scene>
