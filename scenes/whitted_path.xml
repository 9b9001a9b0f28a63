<!-- whitted_path: the physical twin of scenes/whitted.xml. `path` with all
     interreflections, and a `constant` environment of radiance L_a where
     `whitted` has its ambient term. Needs mi_local.register() (phong BSDF). -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="128"/>
    <default name="max_depth" value="8"/>
    <default name="ambient" value="0.1"/>


    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <emitter type="constant">
        <rgb name="radiance" value="$ambient, $ambient, $ambient"/>
    </emitter>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 2, 6" target="0, 0, 0" up="0, 1, 0"/>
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

    <emitter type="d3dpoint">
        <point name="position" value="2, 4, 3"/>
        <rgb name="intensity" value="25, 24, 22"/>
    </emitter>

    <emitter type="d3dspot">
        <transform name="to_world">
            <lookat origin="-3, 3, 1" target="-1, -1, -1" up="0, 1, 0"/>
        </transform>
        <rgb name="intensity" value="10, 12, 20"/>
        <float name="theta" value="25"/>
        <float name="phi" value="45"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
            <translate y="-1"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.6, 0.6"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" value="-1.2, -0.3, -0.5"/>
        <float name="radius" value="0.7"/>
        <bsdf type="phong">
            <rgb name="diffuse_reflectance" value="0.6, 0.2, 0.15"/>
            <float name="specular_reflectance" value="0.3"/>
            <float name="exponent" value="60"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" value="0.4, -0.4, -1.2"/>
        <float name="radius" value="0.6"/>
        <bsdf type="conductor"/>
    </shape>

    <shape type="sphere">
        <point name="center" value="1.2, -0.5, 0.6"/>
        <float name="radius" value="0.5"/>
        <bsdf type="dielectric"/>
    </shape>
</scene>
